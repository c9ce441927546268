"""Wave speed against frequency on the FE wire (thesis section 3.4, Table 3.2, Appendix C).

:func:`tone_burst_run` drives a single tensioned wire with a Hann-windowed tone burst at
one point and records the wire displacement at a chain of stations downstream;
:func:`tone_burst_speeds` measures from it the carrier (phase) and envelope (group)
speed between the first and last station and returns them next to eq. (3.69) and
d omega / d k.  :func:`pulse_run` does the same with a smooth broadband pulse (string
speed check).  :func:`table_3_2` runs the three thesis frequencies.

The domain is sized from the wave speeds so that no reflection from either end
reaches the stations before the record ends (ends are also absorbing dashpots
sqrt(T mu), matched for strings): fastest significant speed c_fast = group velocity
at f0 (1 + 4 / n_cycles) x 1.1 (the burst spectrum is down > 60 dB beyond its
main lobe f0 (1 +- 2 / n_cycles)), record length = burst + travel to the last
station at the string speed (the slowest wave) + 25 % of the travel.

No plotting, no I/O: every function returns arrays / dicts.
"""

from __future__ import annotations

import math
import time

import numpy as np

from .. import waves
from ..catenary import CatenaryModel, parse_description

TABLE_3_1 = dict(T=22e3, mu=1.35, EI=100e9 * 1790e-12)  # N, kg/m, N m^2 (= 179 N m^2)


def absorbing_wire(length, T, mu, EI, k_hold=1e-3):
    """Single wire with absorbing (dashpot sqrt(T mu)) ends, held by a negligible spring.

    ``single_wire_description(..., end="absorbing")`` alone cannot be built into a
    :class:`CatenaryModel`: with no fixed DOF and no support spring the static
    form-finding is singular (SolverError "a wire is not held").  A steady-arm spring of
    ``k_hold`` N/m at both ends (1e-3: impedance k/omega < 1e-5 of sqrt(T mu) above 1 Hz)
    makes the static problem regular without changing the waves.
    """
    data = {
        "name": "single tensioned wire, absorbing ends",
        "layout": {"n_spans": 1, "span": float(length)},
        "wires": [
            {
                "name": "contact", "role": "contact", "tension": float(T), "mass_per_length": float(mu),
                "EI": float(EI), "end": "absorbing",
            }
        ],
        "supports": {"steady_arm_stiffness": float(k_hold)},
    }
    return parse_description(data, source="absorbing wire")


def _layout(t_end, c_fast, d_first, d_last, margin=5.0):
    """Source position and line length so that end reflections miss the stations until t_end.

    A wave reflected at the left end reaches station x at (x_s + x) / c; at the right end
    (L - x_s + L - x) / c; both must exceed t_end for the farthest/nearest station.
    """
    x_s = max(0.5 * (c_fast * t_end - d_first), 0.0) + margin
    d_right = max(0.5 * (c_fast * t_end - d_last), 0.0) + margin
    return x_s, x_s + d_last + d_right


def tone_burst_run(
    f0,
    n_cycles=10,
    distance=40.0,
    offset=10.0,
    T=TABLE_3_1["T"],
    mu=TABLE_3_1["mu"],
    EI=TABLE_3_1["EI"],
    element_length=0.25,
    dt=1e-4,
    scheme="newmark",
    alpha=-0.1,
    amplitude=10.0,
    station_spacing=None,
    pulse=None,
):
    """Simulate a tone burst (or a given ``pulse``) travelling along a single wire.

    Stations: from x_s + offset to x_s + offset + distance, spacing ``station_spacing``
    (default: the largest multiple of the element length <= a quarter wavelength at f0, so the
    carrier phase can be unwrapped along the chain).  ``pulse``: optional (callable F(t),
    duration, c_fast) replacing the burst.

    Returns a dict: t, x (stations), z (n_stations, n_t) displacement, v (velocity), force,
    x_source, length, t_end, wall time and the model's element length.
    """
    if pulse is None:
        duration = n_cycles / f0
        force = lambda tt: waves.hann_burst(tt, f0, n_cycles, amplitude)  # noqa: E731
        c_fast = 1.1 * float(waves.group_velocity_f(f0 * (1 + 4.0 / n_cycles), T, mu, EI))
    else:
        force, duration, c_fast = pulse
    c_slow = float(waves.string_speed(T, mu))
    d_last = offset + distance
    t_end = duration + 1.25 * d_last / c_slow
    x_s, length = _layout(t_end, c_fast, offset, d_last)
    desc = absorbing_wire(length, T, mu, EI)
    model = CatenaryModel(desc, element_length=element_length, gravity=0.0)
    h = float(np.diff(model.mesh.x).max())
    if station_spacing is None:
        lam = float(waves.phase_velocity_f(f0, T, mu, EI)) / f0 if f0 else distance
        station_spacing = max(1, int(0.25 * lam / h)) * h
    n_st = int(round(distance / station_spacing)) + 1
    xst = x_s + offset + np.linspace(0.0, distance, n_st)
    sim = model.dynamics(dt, scheme=scheme, alpha=alpha)
    n_t = int(math.ceil(t_end / dt))
    t = dt * np.arange(n_t + 1)
    z = np.zeros((n_st, n_t + 1))
    v = np.zeros((n_st, n_t + 1))
    F = force(t)
    p = model.point(x_s)
    t0 = time.perf_counter()
    for n in range(1, n_t + 1):
        sim.step_point(p, F[n])
        z[:, n] = sim.wire_displacement(xst)
        v[:, n] = sim.wire_velocity(xst)
    wall = time.perf_counter() - t0
    # consistency of the fast path with the public interpolation (last step)
    assert np.allclose(z[:, -1], sim.wire_displacement(xst), rtol=1e-12, atol=1e-300)
    return dict(
        t=t, x=xst, z=z, v=v, force=F, x_source=x_s, length=length, t_end=t_end, wall=wall,
        element_length=h, n_dof=model.n_dof, dt=dt,
    )


def tone_burst_speeds(f0, n_cycles=10, envelope_method="centroid", **kw):
    """Carrier and envelope speeds of a tone burst between the first and last station.

    Phase: carrier delay at f0 unwrapped along the station chain
    (:func:`waves.phase_delays_chain`), then the two-station estimate
    :func:`waves.arrival_time_phase` with that as its guess.  Group: envelope delay
    (:func:`waves.envelope_delay`, band-pass f0 +- 25 %).  Returns a dict with the measured
    speeds, eq. (3.69) / d omega / d k, relative errors and the run data.
    """
    T = kw.get("T", TABLE_3_1["T"])
    mu = kw.get("mu", TABLE_3_1["mu"])
    EI = kw.get("EI", TABLE_3_1["EI"])
    r = tone_burst_run(f0, n_cycles, **kw)
    t, x, z = r["t"], r["x"], r["z"]
    dx = x[-1] - x[0]
    chain = waves.phase_delays_chain(t, z, f0)
    tau_p = waves.arrival_time_phase(t, z[0], z[-1], f0, guess=chain[-1])
    tau_g = waves.envelope_delay(t, z[0], z[-1], f0, method=envelope_method)
    cp_th = float(waves.phase_velocity_f(f0, T, mu, EI))
    cg_th = float(waves.group_velocity_f(f0, T, mu, EI))
    cp, cg = dx / tau_p, dx / tau_g
    return dict(
        f0=f0,
        phase_speed=cp,
        group_speed=cg,
        phase_theory=cp_th,
        group_theory=cg_th,
        phase_error=(cp - cp_th) / cp_th,
        group_error=(cg - cg_th) / cg_th,
        chain_delays=chain,
        run=r,
    )


def table_3_2(freqs=(20.0, 50.0, 100.0), dts=None, scheme="newmark", alpha=-0.1, envelope_method="stft", **kw):
    """Measured carrier / envelope speeds at the thesis frequencies (Table 3.2 analogue).

    ``dts``: time step per frequency (default 1e-4 s at all; the thesis used 3e-3 and 1e-3 s).
    ``envelope_method="stft"`` is the thesis's spectrogram-at-f0 delay.  Returns arrays
    f, dt, phase_speed, phase_theory (3.69), phase_discrete, group_speed, group_theory
    (d omega/dk), group_discrete (the discrete model's speeds, :func:`waves.discrete_velocities_f`).
    """
    dts = list(dts) if dts is not None else [1e-4] * len(freqs)
    T = kw.get("T", TABLE_3_1["T"])
    mu = kw.get("mu", TABLE_3_1["mu"])
    EI = kw.get("EI", TABLE_3_1["EI"])
    al = 0.0 if scheme == "newmark" else alpha
    rows = []
    for f, d in zip(freqs, dts):
        r = tone_burst_speeds(f, dt=d, scheme=scheme, alpha=alpha, envelope_method=envelope_method, **kw)
        cpd, cgd = waves.discrete_velocities_f(f, T, mu, EI, h=r["run"]["element_length"], dt=d, alpha=al)
        r.update(phase_discrete=cpd, group_discrete=cgd, dt=d)
        rows.append(r)
    keys = ("dt", "phase_speed", "phase_theory", "phase_discrete", "group_speed", "group_theory", "group_discrete")
    out = {k: np.array([r[k] for r in rows]) for k in keys}
    out["f"] = np.asarray(freqs, dtype=float)
    return out


def pulse_run(
    duration=0.02,
    distance=40.0,
    offset=10.0,
    T=TABLE_3_1["T"],
    mu=TABLE_3_1["mu"],
    EI=0.0,
    amplitude=100.0,
    element_length=0.25,
    dt=2e-4,
    scheme="newmark",
    alpha=-0.1,
):
    """A smooth Hann force pulse F = A sin^2(pi t / duration) on a (string-like) wire; two
    stations at x_s + offset and x_s + offset + distance.  On a string the velocity at x is
    c / (2 T) F(t - |x - x_s| / c): a delayed copy of the pulse.  Returns :func:`tone_burst_run`'s
    dict; the speed is distance / delay."""
    c0 = float(waves.string_speed(T, mu))
    f_top = 3.0 / duration  # the Hann pulse spectrum is negligible beyond ~ 3 / duration
    c_fast = 1.1 * max(c0, float(waves.group_velocity_f(f_top, T, mu, EI)))
    force = lambda tt: np.where((tt >= 0) & (tt <= duration), amplitude * np.sin(np.pi * tt / duration) ** 2, 0.0)  # noqa: E731
    return tone_burst_run(
        0.0, distance=distance, offset=offset, T=T, mu=mu, EI=EI, element_length=element_length, dt=dt,
        scheme=scheme, alpha=alpha, station_spacing=distance, pulse=(force, duration, c_fast),
    )

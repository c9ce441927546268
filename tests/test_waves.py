"""Wave physics of the FE wire against the thesis's chapter 3 (pantocat.waves).

(a) natural frequencies of the simply supported tensioned beam (Table 3.1) from the FE
    generalized eigenproblem vs eq. (3.34);
(b) a pulse on a string-like wire travels at sqrt(T/mu);
(c) tone bursts on the Table 3.1 beam: the carrier moves at the phase velocity (3.69), the
    envelope at the group velocity d omega / d k.
Every reference speed is computed from pantocat.waves and the formulas are pinned to the
numbers of shared/reference/README.md.
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
import scipy.sparse.linalg as sla
from scipy import signal

from pantocat import waves
from pantocat.catenary import CatenaryModel, single_wire_description
from pantocat.studies import dispersion

# Table 3.1
L_BEAM, X_FORCE, X_MEAS = 400.0, 95.0, 135.0
T, MU = 22e3, 1.35
EI = 100e9 * 1790e-12  # = 179 N m^2
P = -180.0

FREQS = (20.0, 50.0, 100.0)
README_PHASE = (128.16, 130.63, 138.00)  # eq. 3.69, shared/reference/README.md
README_GROUP = (129.15, 136.50, 157.92)  # d omega / d k of the same relation


# ------------------------------------------------------------------------------------------------
# formulas
# ------------------------------------------------------------------------------------------------
def test_readme_numbers_pin_the_formulas():
    assert EI == pytest.approx(179.0, rel=1e-12)
    cp = waves.phase_velocity_f(np.array(FREQS), T, MU, EI)
    cg = waves.group_velocity_f(np.array(FREQS), T, MU, EI)
    np.testing.assert_allclose(cp, README_PHASE, atol=0.01)
    np.testing.assert_allclose(cg, README_GROUP, atol=0.01)
    assert float(waves.string_speed(22e3, 1.35)) == pytest.approx(127.66, abs=0.01)  # c_CW
    assert float(waves.string_speed(16e3, 1.08)) == pytest.approx(121.72, abs=0.01)  # c_MW


def test_dispersion_relations_are_consistent():
    f = np.linspace(0.5, 300.0, 200)
    w = 2 * np.pi * f
    k = waves.k_of_f(f, T, MU, EI)
    # k solves (3.26): EI k^4 - mu w^2 + T k^2 = 0, and omega(k) inverts it
    np.testing.assert_allclose(EI * k**4 + T * k**2, MU * w**2, rtol=1e-12)
    np.testing.assert_allclose(waves.omega_of_k(k, T, MU, EI), w, rtol=1e-12)
    # (3.69) is (3.27) at k(f)
    np.testing.assert_allclose(waves.phase_velocity_f(f, T, MU, EI), waves.phase_velocity_k(k, T, MU, EI), rtol=1e-12)
    np.testing.assert_allclose(waves.phase_velocity_k(k, T, MU, EI), w / k, rtol=1e-12)
    # group velocity: closed form at f == (3.28) at k(f) == printed form of (3.28) == d omega/dk numerically
    cg_f = waves.group_velocity_f(f, T, MU, EI)
    cg_k = waves.group_velocity_k(k, T, MU, EI)
    cg_328 = EI * k**2 / (np.sqrt(MU) * np.sqrt(T + EI * k**2)) + waves.phase_velocity_k(k, T, MU, EI)
    dk = 1e-6 * k
    cg_num = (waves.omega_of_k(k + dk, T, MU, EI) - waves.omega_of_k(k - dk, T, MU, EI)) / (2 * dk)
    np.testing.assert_allclose(cg_f, cg_k, rtol=1e-12)
    np.testing.assert_allclose(cg_k, cg_328, rtol=1e-12)
    np.testing.assert_allclose(cg_k, cg_num, rtol=1e-8)
    # dispersive beam: c_g > c_phi > sqrt(T/mu), both increasing with f
    c0 = waves.string_speed(T, MU)
    cp = waves.phase_velocity_f(f, T, MU, EI)
    assert np.all(cg_f > cp) and np.all(cp > c0)
    assert np.all(np.diff(cp) > 0) and np.all(np.diff(cg_f) > 0)
    # string limit EI = 0: both speeds are sqrt(T/mu), k = omega / c0
    np.testing.assert_allclose(waves.phase_velocity_f(f, T, MU, 0.0), c0, rtol=1e-14)
    np.testing.assert_allclose(waves.group_velocity_f(f, T, MU, 0.0), c0, rtol=1e-14)
    np.testing.assert_allclose(waves.k_of_f(f, T, MU, 0.0), w / c0, rtol=1e-14)


def test_natural_frequencies_ss_formula():
    n = 650
    fj = waves.natural_frequencies_ss(n, L_BEAM, T, MU, EI)
    j = np.arange(1, n + 1)
    kj = j * np.pi / L_BEAM
    # eq. (3.34) written out
    wj = kj * np.sqrt(T / MU + kj**2 * EI / MU)
    np.testing.assert_allclose(waves.natural_frequencies_ss(n, L_BEAM, T, MU, EI, angular=True), wj, rtol=1e-14)
    np.testing.assert_allclose(fj, wj / (2 * np.pi), rtol=1e-14)
    # string limit: harmonic series c0 j / (2 L)
    np.testing.assert_allclose(
        waves.natural_frequencies_ss(n, L_BEAM, T, MU, 0.0), j * waves.string_speed(T, MU) / (2 * L_BEAM), rtol=1e-13
    )
    # standing waves: each mode's frequency lies on the dispersion curve with k = j pi / L
    np.testing.assert_allclose(waves.phase_velocity_f(fj, T, MU, EI), 2 * np.pi * fj / kj, rtol=1e-12)
    # 650 modes (thesis) reach ~114 Hz
    assert 110 < fj[-1] < 118


# ------------------------------------------------------------------------------------------------
# (a) FE natural frequencies
# ------------------------------------------------------------------------------------------------
def test_fe_natural_frequencies_table_3_1(record_property):
    t0 = time.perf_counter()
    desc = single_wire_description(length=L_BEAM, tension=T, mass_per_length=MU, EI=EI, end="pinned")
    model = CatenaryModel(desc, element_length=0.25, gravity=0.0)
    h = np.diff(model.mesh.x)
    np.testing.assert_allclose(h, 0.25, rtol=1e-12)  # 1600 equal elements of 0.25 m
    assert len(h) == 1600 and model.n_dof == 2 * 1601 - 2  # pinned: both end z fixed
    t1 = time.perf_counter()
    # shift-invert below the lowest mode (sigma < 0: K - sigma M is SPD)
    w2 = sla.eigsh(model.K.tocsc(), k=50, M=model.M.tocsc(), sigma=-1.0, which="LM", return_eigenvectors=False)
    t2 = time.perf_counter()
    f_fe = np.sort(np.sqrt(w2)) / (2 * np.pi)
    f_ex = waves.natural_frequencies_ss(50, L_BEAM, T, MU, EI)
    err = np.abs(f_fe / f_ex - 1)
    record_property("max_rel_error", float(err.max()))
    record_property("assembly_s", t1 - t0)
    record_property("eigsh_s", t2 - t1)
    print(f"\n(a) 50 modes: max rel. error {err.max():.2e}; assembly {t1 - t0:.3f} s, eigsh {t2 - t1:.3f} s")
    assert err.max() < 1e-3
    # cubic Hermite elements: error ~ (k h)^4, far below the requirement here (mode 50: 64 elements/wavelength)
    assert err.max() < 1e-8
    # the FE frequencies are upper bounds (consistent mass, Rayleigh-Ritz)
    assert np.all(f_fe >= f_ex * (1 - 1e-9))


# ------------------------------------------------------------------------------------------------
# modal solution (3.32)-(3.33) vs FE
# ------------------------------------------------------------------------------------------------
def test_modal_acceleration_matches_fe_step_response():
    """Eq. (3.32) is the response to a step load P switched on at t = 0; the FE beam (Table 3.1,
    Newmark average acceleration) gives the same acceleration at x = 135 m once both are
    low-passed at 40 Hz (well inside the 650-mode band, ~114 Hz)."""
    dt = 2e-4
    desc = single_wire_description(length=L_BEAM, tension=T, mass_per_length=MU, EI=EI, end="pinned")
    model = CatenaryModel(desc, element_length=0.25, gravity=0.0)
    sim = model.dynamics(dt, scheme="newmark")
    n = int(round(0.8 / dt))
    t = dt * np.arange(n + 1)
    a_fe = np.zeros(n + 1)
    p = model.point(X_FORCE)
    for i in range(1, n + 1):
        sim.step_point(p, P)
        a_fe[i] = sim.wire_acceleration(X_MEAS)
    # the load jumps between t_0 and t_1: the trapezoidal rule sees it at t = dt / 2
    a_modal = waves.modal_acceleration(X_FORCE, X_MEAS, t - dt / 2, L_BEAM, T, MU, EI, P, n_modes=650)
    b = signal.firwin(int(4 / (40.0 * dt)) | 1, 40.0, fs=1 / dt)
    lp = lambda x: signal.fftconvolve(x, np.convolve(b, b), mode="same")  # noqa: E731 zero phase
    A, B = lp(a_fe), lp(a_modal)
    sel = (t > 0.15) & (t < 0.7)  # away from the filter's edge at t = 0.8 s
    rel = np.sqrt(np.mean((A - B)[sel] ** 2) / np.mean(B[sel] ** 2))
    assert np.abs(B[sel]).max() > 10.0  # a real signal (m/s^2), the front has passed x = 135 m
    assert rel < 0.01, rel
    # nothing arrives before the fastest significant waves: the string front 40 m / c0 = 0.313 s
    # is preceded only by the dispersive (faster) high-frequency precursor, which the
    # low-pass removes: before 0.2 s the filtered acceleration is quiet
    early = t < 0.2
    assert np.abs(B[early]).max() < 0.02 * np.abs(B[sel]).max()
    # A_j omega_j^2 = 2 P / (mu L): the modal amplitudes of (3.33)
    j = np.arange(1, 11)
    kj = j * np.pi / L_BEAM
    Aj = 2 * P / L_BEAM / (EI * kj**4 + T * kj**2)
    wj = waves.natural_frequencies_ss(10, L_BEAM, T, MU, EI, angular=True)
    np.testing.assert_allclose(Aj * wj**2, 2 * P / (MU * L_BEAM), rtol=1e-12)


# ------------------------------------------------------------------------------------------------
# (b) string pulse
# ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("EI_string", [0.0, 1e-6])
def test_string_pulse_travels_at_sqrt_T_over_mu(EI_string):
    duration, dt = 0.02, 1e-4
    r = dispersion.pulse_run(duration=duration, distance=40.0, offset=10.0, EI=EI_string, dt=dt, amplitude=100.0)
    t, x, v = r["t"], r["x"], r["v"]
    c0 = float(waves.string_speed(T, MU))
    # geometry: no reflection reaches a station within the record, even at 1.1 c0
    xs, Lw, t_end = r["x_source"], r["length"], t[-1]
    for xi in x:
        assert (xs + xi) / (1.1 * c0) > t_end  # via the left end
        assert (2 * Lw - xs - xi) / (1.1 * c0) > t_end  # via the right end
    # the pulse has fully passed the far station before the record ends
    assert (x[-1] - xs) / c0 + duration < t_end
    dx = x[1] - x[0]
    assert dx == pytest.approx(40.0)
    # arrival by peak time (the velocity is the delayed pulse) and by cross-correlation
    tp = [float(t[np.argmax(vi)]) for vi in v]
    c_peak = dx / (tp[1] - tp[0])
    c_xcorr = dx / waves.arrival_delay_xcorr(t, v[0], v[1])
    for c in (c_peak, c_xcorr):
        assert c == pytest.approx(c0, rel=5e-3)
    assert c_xcorr == pytest.approx(c0, rel=1e-3)
    # absolute arrival (pulse peak at duration / 2) and d'Alembert amplitude v = c F / (2 T)
    t_first = duration / 2 + (x[0] - xs) / c0
    assert waves.arrival_delay_xcorr(t, r["force"], v[0]) == pytest.approx(t_first - duration / 2, rel=2e-3)
    for vi in v:
        assert vi.max() == pytest.approx(c0 * 100.0 / (2 * T), rel=1e-2)
    # non-dispersive: the shape is kept (the far record is the near one shifted)
    shift = int(round((dx / c0) / dt))
    assert np.max(np.abs(v[1][shift:] - v[0][:-shift])) < 0.03 * v[0].max()


# ------------------------------------------------------------------------------------------------
# measurement helpers on an exactly propagated synthetic wave (no FE)
# ------------------------------------------------------------------------------------------------
def _propagate(t, s, dx, f_hi=None):
    """Exact propagation over dx of a causal record s(t) on the Table 3.1 beam: S e^{-i k dx}."""
    n = len(t)
    nfft = 4 * n
    S = np.fft.rfft(s, nfft)
    f = np.fft.rfftfreq(nfft, t[1] - t[0])
    k = waves.k_of_f(f, T, MU, EI)
    return np.fft.irfft(S * np.exp(-1j * k * dx), nfft)[:n]


@pytest.mark.parametrize("f0", FREQS)
def test_helpers_on_exact_dispersive_wave(f0):
    dt = 2e-4
    t = dt * np.arange(int(1.2 / dt))
    s1 = waves.hann_burst(t, f0, 10, 1.0, t0=0.05)
    dx = 40.0
    s2 = _propagate(t, s1, dx)
    cp, cg = float(waves.phase_velocity_f(f0, T, MU, EI)), float(waves.group_velocity_f(f0, T, MU, EI))
    # carrier: unwrapped along a chain of stations 0.25 m apart
    xs = np.arange(0.0, dx + 1e-9, 0.25)
    chain = np.array([_propagate(t, s1, d) for d in xs])
    tau_chain = waves.phase_delays_chain(t, chain, f0)
    np.testing.assert_allclose(tau_chain[1:], xs[1:] / cp, rtol=1e-9)
    tau_p = waves.arrival_time_phase(t, s1, s2, f0, guess=tau_chain[-1])
    assert dx / tau_p == pytest.approx(cp, rel=1e-9)
    # envelope: all three estimators give the group velocity
    for m in ("centroid", "peak", "stft"):
        tau_g = waves.envelope_delay(t, s1, s2, f0, method=m)
        assert dx / tau_g == pytest.approx(cg, rel=5e-3), m
    assert dx / waves.envelope_delay(t, s1, s2, f0, filter_method="remez") == pytest.approx(cg, rel=5e-3)
    # the envelope delay measures c_g, not c_phi (Table 3.2 compares it with c_phi)
    if f0 == 100.0:
        tau_g = waves.envelope_delay(t, s1, s2, f0)
        assert abs(dx / tau_g - cp) / cp > 0.1
        # and it is no valid first guess for the carrier: it picks another 2 pi branch
        assert abs(waves.arrival_time_phase(t, s1, s2, f0, guess=tau_g) - tau_p) > 1.0 / f0


def test_bandpass_is_zero_phase():
    fs, f0 = 5000.0, 50.0
    t = np.arange(int(2 * fs)) / fs
    x = waves.hann_burst(t, f0, 20, t0=0.5)
    y = waves.bandpass(x, fs, f0)
    # an in-band burst passes unchanged in phase and (nearly) in amplitude
    assert np.max(np.abs(y - x)) < 0.02
    assert waves.arrival_delay_xcorr(t, x, y) == pytest.approx(0.0, abs=1 / fs)
    # out-of-band tones are removed
    z = np.sin(2 * np.pi * 5 * t) + np.sin(2 * np.pi * 200 * t)
    assert np.max(np.abs(waves.bandpass(z, fs, f0)[2000:-2000])) < 1e-3


# ------------------------------------------------------------------------------------------------
# (c) tone bursts on the Table 3.1 beam
# ------------------------------------------------------------------------------------------------
def _dt_for(f0, eps=1e-3):
    """Largest of (5e-4, 2e-4, 1e-4, ...) s with Newmark period error (omega dt)^2 / 12 <= eps/1.2."""
    w = 2 * np.pi * f0
    dt_max = math.sqrt(12 * eps / 1.2) / w
    for d in (5e-4, 2e-4, 1e-4, 5e-5):
        if d <= dt_max:
            return d
    return 2.5e-5


@pytest.mark.slow
@pytest.mark.parametrize("f0, cp_readme, cg_readme", list(zip(FREQS, README_PHASE, README_GROUP)))
def test_tone_burst_phase_and_group_velocity(f0, cp_readme, cg_readme, record_property):
    n_cycles = 10
    dt = _dt_for(f0)
    assert (2 * np.pi * f0 * dt) ** 2 / 12 < 1e-3
    t0 = time.perf_counter()
    res = dispersion.tone_burst_speeds(f0, n_cycles=n_cycles, distance=40.0, offset=10.0, dt=dt, element_length=0.25)
    wall = time.perf_counter() - t0
    r = res["run"]
    t, x = r["t"], r["x"]
    h = r["element_length"]
    cp_th, cg_th = res["phase_theory"], res["group_theory"]
    assert cp_th == pytest.approx(cp_readme, abs=0.01) and cg_th == pytest.approx(cg_readme, abs=0.01)
    # mesh: cubic Hermite elements are accurate far below 20 elements per wavelength (100 Hz:
    # 5.5 per wavelength); Bloch-wave analysis of the mesh alone bounds its error here
    cp_h, cg_h = waves.discrete_velocities_f(f0, T, MU, EI, h=h)
    assert abs(cp_h / cp_th - 1) < 2e-4 and abs(cg_h / cg_th - 1) < 2e-3
    # geometry: stations 40 m apart, reflections from both ends arrive after the record at
    # the fastest significant group speed (main lobe f0 (1 +- 2/N); 1.1 x c_g at f0 (1 + 4/N))
    c_fast = 1.1 * float(waves.group_velocity_f(f0 * (1 + 4.0 / n_cycles), T, MU, EI))
    xs, Lw, t_end = r["x_source"], r["length"], t[-1]
    assert x[-1] - x[0] == pytest.approx(40.0)
    assert (xs + x[0]) / c_fast > t_end and (2 * Lw - xs - x[-1]) / c_fast > t_end
    # the burst has left the far station by t_end (travel at the slowest speed, sqrt(T/mu))
    assert n_cycles / f0 + (x[-1] - xs) / float(waves.string_speed(T, MU)) < t_end
    z_far = r["z"][-1]
    assert np.max(np.abs(z_far[-int(0.05 / dt) :])) < 1e-3 * np.max(np.abs(z_far))

    record_property("phase_error", res["phase_error"])
    record_property("group_error", res["group_error"])
    record_property("wall_s", wall)
    print(
        f"\n(c) {f0:g} Hz dt {dt:g}: c_phi {res['phase_speed']:.3f} (eq. 3.69 {cp_th:.3f}, err {res['phase_error']:+.2e}); "
        f"c_g {res['group_speed']:.3f} (d omega/dk {cg_th:.3f}, err {res['group_error']:+.2e}); {wall:.2f} s"
    )
    assert abs(res["phase_error"]) < 0.01
    assert abs(res["group_error"]) < 0.01
    # the residual phase error is the known numerical dispersion (mesh + Newmark) of the scheme
    cp_disc, cg_disc = waves.discrete_velocities_f(f0, T, MU, EI, h=h, dt=dt)
    assert res["phase_speed"] == pytest.approx(cp_disc, rel=2e-4)
    # carrier chain: the delay grows linearly with distance at c_phi
    slope = np.polyfit(res["chain_delays"], x - x[0], 1)[0]
    assert slope == pytest.approx(cp_th, rel=0.01)
    # the two speeds are distinguishable (they differ by 0.8 / 4.5 / 14 %)
    assert abs(res["group_speed"] - res["phase_speed"]) > 0.5 * (cg_th - cp_th)
    # all envelope estimators agree with c_g
    for m in ("peak", "stft"):
        cg_m = (x[-1] - x[0]) / waves.envelope_delay(t, r["z"][0], r["z"][-1], f0, method=m)
        assert cg_m == pytest.approx(cg_th, rel=0.01), m


@pytest.mark.slow
def test_tone_burst_hht_100hz():
    """HHT-alpha with the thesis's alpha = -0.1 at dt = 1e-4 s gives the same speeds at 100 Hz."""
    res = dispersion.tone_burst_speeds(100.0, n_cycles=10, dt=1e-4, scheme="hht", alpha=-0.1)
    assert abs(res["phase_error"]) < 0.01
    assert abs(res["group_error"]) < 0.01
    cp_disc, _ = waves.discrete_velocities_f(100.0, T, MU, EI, h=res["run"]["element_length"], dt=1e-4, alpha=-0.1)
    assert res["phase_speed"] == pytest.approx(cp_disc, rel=2e-4)


@pytest.mark.parametrize("scheme, alpha", [("newmark", 0.0), ("hht", -0.1)])
def test_thesis_time_step_measures_the_discrete_group_velocity(scheme, alpha):
    """Table 3.2 at the thesis's dt = 1e-3 s: the spectrogram (STFT at f0) delay is the envelope
    delay, i.e. the group velocity of the *discrete* model (Newmark/HHT period error
    ~ (omega dt)^2/12 slows it), not eq. (3.69); the carrier moves at the discrete phase
    velocity.  (The thesis's 'agreement' with (3.69) is c_g > c_phi partly cancelled by the
    time-step error.)"""
    tab = dispersion.table_3_2(FREQS, dts=[1e-3] * 3, scheme=scheme, alpha=alpha, envelope_method="stft")
    np.testing.assert_allclose(tab["phase_speed"], tab["phase_discrete"], rtol=2e-3)
    np.testing.assert_allclose(tab["group_speed"], tab["group_discrete"], rtol=1e-2)
    # the time step slows both speeds below the continuum ones, more at higher frequency
    assert np.all(tab["phase_discrete"] < tab["phase_theory"])
    assert np.all(np.diff(tab["phase_theory"] - tab["phase_discrete"]) > 0)
    # and yet the envelope is faster than eq. (3.69) at 50 and 100 Hz
    assert np.all(tab["group_speed"][1:] > tab["phase_theory"][1:] * 1.01)

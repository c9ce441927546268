"""Thesis chapter 4 studies: reflection and transmission at a lumped mass and a dropper.

:func:`reflection_study` gives the coefficients of :mod:`pantocat.reflection` against
frequency for the claw masses of Table 4.1 (0.195 kg, 1 kg; Fig. 4.2) and for a dropper
between contact and messenger wire with a wave incident on either wire (Figs 4.5-4.8),
the 0 Hz values (4.86)-(4.87), and FE checks: a force pulse on the FE string with a
point mass, transmitted amplitude spectrum against ``2 Z / (2 Z + i omega m)`` and the
thesis's printed eq. (4.78) ``Z / (Z + i omega m)``; and the same on two FE wires joined
by one dropper against the analytic junction ("FEM A" of §4.3.2).  No I/O, no plots.
"""

from __future__ import annotations

import math

import numpy as np

from .. import reflection
from ..catenary import CatenaryModel, parse_description, reference_description
from .chapter2 import StudyResult


def fe_mass_transmission(m=1.0, T=22e3, mu=1.35, L=200.0, xm=100.0, xf=40.0, x1=70.0, x2=130.0,
                         dt=1e-4, element_length=0.1, tau=3e-3):
    """|T(f)| of a point mass on the FE string (EI -> 0, absorbing ends), from a force pulse.

    A Gaussian force pulse (width ``tau``) at ``xf``; the incident wave is recorded at
    ``x1`` before the reflection from the mass at ``xm`` returns, the transmitted wave at
    ``x2``; |T| is the ratio of their amplitude spectra (a string does not disperse).
    Returns (f [Hz], |T|, mask of the frequencies where the pulse has energy).
    """
    data = {"layout": {"n_spans": 1, "span": float(L)},
            "wires": [{"role": "contact", "tension": float(T), "mass_per_length": float(mu), "EI": 1e-3,
                       "end": "absorbing"}],
            "point_masses": [{"x": float(xm), "mass": float(m)}]}
    model = CatenaryModel(parse_description(data, "FE mass check"), element_length=element_length, gravity=0.0)
    sim = model.dynamics(dt, scheme="newmark")
    c = math.sqrt(T / mu)
    t0 = 4 * tau
    t_inc, t_ref, t_tr = (x1 - xf) / c + t0, (2 * xm - x1 - xf) / c + t0, (x2 - xf) / c + t0
    n = int((t_tr + 0.15) / dt)
    v = np.empty((n, 2))
    stations = np.array([x1, x2])
    for i in range(n):
        t = (i + 1) * dt
        sim.step([xf], [100.0 * math.exp(-((t - t0) / tau) ** 2)])
        v[i] = sim.wire_velocity(stations)
    t = dt * np.arange(1, n + 1)
    w1 = (t > t_inc - 0.1) & (t < 0.5 * (t_inc + t_ref))
    w2 = (t > t_tr - 0.1) & (t < t_tr + 0.15)
    nf = 1 << (2 * n - 1).bit_length()
    V1 = np.fft.rfft(np.where(w1, v[:, 0], 0.0), nf)
    V2 = np.fft.rfft(np.where(w2, v[:, 1], 0.0), nf)
    f = np.fft.rfftfreq(nf, dt)
    good = np.abs(V1) > 1e-3 * np.abs(V1).max()
    return f, np.abs(V2) / np.where(good, np.abs(V1), 1.0), good


def reflection_study(masses=(0.195, 1.0), f_max=120.0, dropper_k=1e5, dropper_d=0.0, dropper_mass=0.195,
                     fe_check=True, fe_f_max=40.0) -> StudyResult:
    """Coefficients vs frequency for claw masses and a dropper, 0 Hz values, FE check."""
    ref = reference_description()
    cw, mw = ref.contact, ref.messenger
    Zc, Zm = reflection.impedance(cw.tension, cw.mass_per_length), reflection.impedance(mw.tension, mw.mass_per_length)
    f = np.linspace(0.0, f_max, 481)
    w = 2 * np.pi * f
    tables = {"mass": {"f [Hz]": f}, "dropper": {"f [Hz]": f}}
    for m in masses:
        r = reflection.junction(w, Zc, m)
        tables["mass"][f"|R| m={m:g} kg"] = np.abs(r["R"])
        tables["mass"][f"|T| m={m:g} kg"] = np.abs(r["T_same"])
        tables["mass"][f"|T| thesis eq. 4.78 m={m:g} kg"] = np.abs(Zc / (Zc + 1j * w * m))
    for inc, (Za, Zb) in {"CW": (Zc, Zm), "MW": (Zm, Zc)}.items():
        r = reflection.junction(w, Za, dropper_mass, Zb, dropper_mass, k=dropper_k, d=dropper_d)
        tables["dropper"][f"|R| {inc} incident"] = np.abs(r["R"])
        tables["dropper"][f"|T same wire| {inc} incident"] = np.abs(r["T_same"])
        tables["dropper"][f"|T other wire| {inc} incident"] = np.abs(r["T_other"])
    summary = {
        "impedance_N_s_per_m": {"contact": Zc, "messenger": Zm},
        "zero_frequency": {"T_CW_to_CW (4.86)": reflection.zero_frequency_transmission(Zc, Zm),
                           "T_MW_to_MW (4.87)": reflection.zero_frequency_transmission(Zm, Zc)},
        "dropper": {"k_N_per_m": dropper_k, "d_N_s_per_m": dropper_d, "clamp_mass_kg": dropper_mass},
    }
    data = {"masses": list(masses)}
    if fe_check:
        m = max(masses)
        ff, Tm, good = fe_mass_transmission(m=m, T=cw.tension, mu=cw.mass_per_length)
        sel = good & (ff > 1.0) & (ff <= fe_f_max)
        wf = 2 * np.pi * ff[sel]
        T2 = np.abs(reflection.junction(wf, Zc, m)["T_same"])
        T1 = np.abs(Zc / (Zc + 1j * wf * m))
        tables["fe_check"] = {"f [Hz]": ff[sel], "|T| FE": Tm[sel], "|T| 2Z/(2Z+iwm)": T2, "|T| Z/(Z+iwm) (4.78)": T1}
        summary["fe_check"] = {"mass_kg": m, "max_rel_diff_vs_2Z": float(np.max(np.abs(Tm[sel] / T2 - 1))),
                               "max_rel_diff_vs_thesis_4_78": float(np.max(np.abs(Tm[sel] / T1 - 1)))}
        fd, R, Ts, To, gd = fe_dropper_transmission(k=dropper_k, clamp=dropper_mass, T_cw=cw.tension,
                                                     mu_cw=cw.mass_per_length, T_mw=mw.tension,
                                                     mu_mw=mw.mass_per_length)
        sd = gd & (fd > 0.5) & (fd <= fe_f_max)
        an = reflection.junction(2 * np.pi * fd[sd], Zc, dropper_mass, Zm, dropper_mass, k=dropper_k)
        tables["fe_dropper"] = {"f [Hz]": fd[sd], "|R| FE": R[sd], "|R|": np.abs(an["R"]),
                                "|T same| FE": Ts[sd], "|T same|": np.abs(an["T_same"]),
                                "|T other| FE": To[sd], "|T other|": np.abs(an["T_other"])}
        summary["fe_dropper_check"] = {
            "max_rel_diff": float(max(np.max(np.abs(R[sd] / np.abs(an["R"]) - 1)),
                                      np.max(np.abs(Ts[sd] / np.abs(an["T_same"]) - 1)),
                                      np.max(np.abs(To[sd] / np.abs(an["T_other"]) - 1))))}
    return StudyResult("reflection", tables, summary, data)


def fe_dropper_transmission(k=1e5, clamp=0.195, L=200.0, xd=100.0, xf=40.0, x1=70.0, x2=130.0, dt=1e-4,
                            element_length=0.1, tau=3e-3, T_cw=22e3, mu_cw=1.35, T_mw=16e3, mu_mw=1.08):
    """|R|, |T_same|, |T_other|(f) of one dropper between FE strings, wave on the contact wire.

    Two string-like wires (EI -> 0, absorbing ends, no gravity) joined by one dropper
    (spring ``k``, clamps ``clamp`` on both wires) at ``xd``; a force pulse on the contact
    wire at ``xf``; incident and reflected waves at ``x1`` (separated in time),
    transmitted waves at ``x2`` on both wires.  Returns (f, |R|, |T_same|, |T_other|, mask).
    """
    data = {"layout": {"n_spans": 1, "span": float(L), "encumbrance": 1.2},
            "wires": [{"role": "contact", "tension": T_cw, "mass_per_length": mu_cw, "EI": 1e-3, "end": "absorbing"},
                      {"role": "messenger", "tension": T_mw, "mass_per_length": mu_mw, "EI": 1e-3, "end": "absorbing"}],
            "droppers": {"positions": [float(xd)], "stiffness": float(k), "mass_per_length": 0.0,
                         "clamp_mass_contact": float(clamp), "clamp_mass_messenger": float(clamp),
                         "tension_only": False},
            "presag": {"target_sag": [0.0]}}
    model = CatenaryModel(parse_description(data, "FE dropper check"), element_length=element_length, gravity=0.0)
    sim = model.dynamics(dt, scheme="newmark")
    c_cw, c_mw = math.sqrt(T_cw / mu_cw), math.sqrt(T_mw / mu_mw)
    t0 = 4 * tau
    t_inc, t_ref = (x1 - xf) / c_cw + t0, (2 * xd - x1 - xf) / c_cw + t0
    t_tr_cw = (x2 - xf) / c_cw + t0
    t_tr_mw = (xd - xf) / c_cw + (x2 - xd) / c_mw + t0
    n = int((max(t_tr_cw, t_tr_mw) + 0.15) / dt)
    rec = np.empty((n, 3))
    for i in range(n):
        t = (i + 1) * dt
        sim.step([xf], [100.0 * math.exp(-((t - t0) / tau) ** 2)])
        rec[i, :2] = model.interpolate(sim.integ.v, np.array([x1, x2]))
        rec[i, 2] = model.interpolate_wire(sim.integ.v, x2, 1)
    t = dt * np.arange(1, n + 1)
    mid = 0.5 * (t_inc + t_ref)
    nf = 1 << (2 * n - 1).bit_length()
    spec = lambda sig, mask: np.fft.rfft(np.where(mask, sig, 0.0), nf)  # noqa: E731
    Vi = spec(rec[:, 0], (t > t_inc - 0.1) & (t < mid))
    Vr = spec(rec[:, 0], (t >= mid) & (t < t_ref + 0.15))
    Vt = spec(rec[:, 1], (t > t_tr_cw - 0.1) & (t < t_tr_cw + 0.15))
    Vo = spec(rec[:, 2], (t > t_tr_mw - 0.1) & (t < t_tr_mw + 0.15))
    f = np.fft.rfftfreq(nf, dt)
    good = np.abs(Vi) > 1e-3 * np.abs(Vi).max()
    den = np.where(good, np.abs(Vi), 1.0)
    return f, np.abs(Vr) / den, np.abs(Vt) / den, np.abs(Vo) / den, good

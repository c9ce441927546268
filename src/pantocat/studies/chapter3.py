"""Thesis chapter 3 studies: dispersion and wave speed against frequency (no I/O, no plots).

:func:`wave_speed_study` puts together

* the dispersion relation of the tensioned Euler-Bernoulli wire: phase velocity
  eq. (3.69) and group velocity d omega / d k against frequency, for the contact and
  the messenger wire of the reference catenary and the Table 3.1 beam, and the
  relative difference between string and beam phase speeds, eq. (3.31) (Fig. 3.2);
* speeds measured on the FE wire with tone bursts (section 3.4, Appendix C): the
  carrier (phase) and the envelope (group) delay between two stations 40 m apart, for
  each frequency and time step, next to eq. (3.69), d omega / d k and the speeds of the
  discretized model (mesh + integrator, :func:`pantocat.waves.discrete_velocities_f`),
  which is the reference the measurement should match (the thesis's Table 3.2 compares
  envelope delays with the phase velocity; they are different speeds).
"""

from __future__ import annotations

import numpy as np

from .. import waves
from ..catenary import reference_description
from .chapter2 import StudyResult
from .dispersion import TABLE_3_1, tone_burst_speeds


def wave_speed_study(freqs=(20.0, 50.0, 100.0), dts=(1e-4, 1e-4, 1e-4), scheme="newmark", alpha=-0.1,
                     n_cycles=10, f_max=200.0, element_length=0.25) -> StudyResult:
    """Dispersion curves and FE-measured phase/group speeds (thesis section 3.4, Fig. 3.2, Table 3.2)."""
    T, mu, EI = TABLE_3_1["T"], TABLE_3_1["mu"], TABLE_3_1["EI"]
    f = np.linspace(0.5, f_max, 400)
    ref = reference_description()
    curves = {"f [Hz]": f,
              "beam_3_1 phase [m/s]": waves.phase_velocity_f(f, T, mu, EI),
              "beam_3_1 group [m/s]": waves.group_velocity_f(f, T, mu, EI)}
    for w in ref.wires:
        cp = waves.phase_velocity_f(f, w.tension, w.mass_per_length, w.EI)
        c0 = waves.string_speed(w.tension, w.mass_per_length)
        curves[f"{w.name} phase [m/s]"] = cp
        curves[f"{w.name} group [m/s]"] = waves.group_velocity_f(f, w.tension, w.mass_per_length, w.EI)
        curves[f"{w.name} string-vs-beam difference eq. 3.31 [%]"] = 100.0 * (cp - c0) / cp
    rows = []
    al = 0.0 if scheme == "newmark" else alpha
    for f0, dt in zip(freqs, dts):
        r = tone_burst_speeds(f0, n_cycles=n_cycles, dt=dt, scheme=scheme, alpha=alpha,
                              element_length=element_length)
        cpd, cgd = waves.discrete_velocities_f(f0, T, mu, EI, h=r["run"]["element_length"], dt=dt, alpha=al)
        rows.append((f0, dt, r["phase_speed"], r["phase_theory"], cpd, r["group_speed"], r["group_theory"], cgd))
    a = np.array(rows, dtype=float).reshape(-1, 8)
    measured = {"f [Hz]": a[:, 0], "dt [s]": a[:, 1],
                "phase measured [m/s]": a[:, 2], "phase eq. 3.69 [m/s]": a[:, 3], "phase discrete [m/s]": a[:, 4],
                "group measured [m/s]": a[:, 5], "group d omega/dk [m/s]": a[:, 6], "group discrete [m/s]": a[:, 7]}
    summary = {
        "string_speed_m_s": {w.name: waves.string_speed(w.tension, w.mass_per_length) for w in ref.wires},
        "measured": [
            {"f_Hz": r[0], "dt_s": r[1], "phase_m_s": r[2], "phase_eq_3_69_m_s": r[3], "phase_discrete_m_s": r[4],
             "phase_error_vs_3_69": (r[2] - r[3]) / r[3], "group_m_s": r[5], "group_theory_m_s": r[6],
             "group_discrete_m_s": r[7], "group_error_vs_theory": (r[5] - r[6]) / r[6]}
            for r in rows
        ],
        "scheme": scheme,
        "alpha": al,
    }
    return StudyResult("wave_speeds", {"dispersion": curves, "measured": measured}, summary,
                       {"curves": curves, "measured": measured, "wires": [w.name for w in ref.wires]})

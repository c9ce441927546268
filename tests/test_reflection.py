"""Reflection / transmission at a lumped mass and a dropper (thesis chapter 4)."""

import numpy as np
import pytest

from pantocat import reflection
from pantocat.studies.chapter4 import fe_mass_transmission

ZC = reflection.impedance(22e3, 1.35)
ZM = reflection.impedance(16e3, 1.08)


def test_mass_solves_the_thesis_system_4_77_with_both_half_wires():
    """The 2x2 system (4.77) itself gives T = 2Z/(2Z + i w m); its printed solution (4.78) drops the 2."""
    m = 1.0
    for w in (2 * np.pi * 10, 2 * np.pi * 50, 2 * np.pi * 100):
        A = np.array([[1.0, 1.0 + 1j * w * m / ZC], [-1.0, 1.0]])
        Rr, Tt = np.linalg.solve(A, [1.0, 1.0])
        r = reflection.junction(w, ZC, m)
        assert r["R"][0] == pytest.approx(Rr, rel=1e-12) and r["T_same"][0] == pytest.approx(Tt, rel=1e-12)
        assert abs(Tt - ZC / (ZC + 1j * w * m)) > 0.05  # the printed (4.78) is a different function


def test_mass_limits_and_energy():
    w = 2 * np.pi * np.array([0.0, 1.0, 30.0, 1e5])
    r = reflection.junction(w, ZC, 0.195)
    assert r["T_same"][0] == 1 and r["R"][0] == 0  # no mass effect at 0 Hz
    assert abs(r["T_same"][-1]) < 1e-2 and r["R"][-1] == pytest.approx(-1, abs=1e-2)  # a wall at high f
    assert np.allclose(reflection.power_balance(r, ZC), 1.0, atol=1e-12)  # lossless
    assert np.allclose(reflection.junction(w, ZC, 0.0)["T_same"], 1.0)


def test_dropper_zero_frequency_coefficients_4_86_4_87():
    a = reflection.zero_frequency_transmission(ZC, ZM)
    assert a == pytest.approx(0.5673, abs=1e-4)  # eq. (4.91)
    w0 = np.array([0.0, 1e-6])
    cw = reflection.junction(w0, ZC, 0.195, ZM, 0.195, k=1e5)
    mw = reflection.junction(w0, ZM, 0.195, ZC, 0.195, k=1e5)
    for r in (cw,):
        assert np.allclose(r["T_same"], a, atol=1e-6) and np.allclose(r["T_other"], a, atol=1e-6)
        assert np.allclose(r["R"], -(1 - a), atol=1e-6)
    assert np.allclose(mw["T_same"], 1 - a, atol=1e-6) and np.allclose(mw["R"], -a, atol=1e-6)


def test_dropper_energy_balance_and_damping():
    w = 2 * np.pi * np.linspace(1.0, 200.0, 50)
    lossless = reflection.junction(w, ZC, 1.0, ZM, 1.0, k=1e5, d=0.0)
    assert np.allclose(reflection.power_balance(lossless, ZC, ZM), 1.0, atol=1e-12)
    damped = reflection.junction(w, ZC, 1.0, ZM, 1.0, k=1e5, d=500.0)
    assert np.all(reflection.power_balance(damped, ZC, ZM) < 1.0)
    # at low frequency the contact wire mainly transmits and the messenger mainly reflects
    # (section 4.2.1, since T_CW(0) = a > 1/2 > T_MW(0) = 1 - a), standard claws 0.195 kg
    wl = 2 * np.pi * np.linspace(0.5, 20.0, 40)
    cw = reflection.junction(wl, ZC, 0.195, ZM, 0.195, k=1e5)
    mw = reflection.junction(wl, ZM, 0.195, ZC, 0.195, k=1e5)
    assert np.all(np.abs(cw["T_same"]) > np.abs(cw["R"]))
    assert np.all(np.abs(mw["R"]) > np.abs(mw["T_same"]))


def test_fe_string_with_point_mass_transmits_2Z_over_2Z_plus_iwm():
    """The FE catenary (string, point mass, absorbing ends) decides between the two formulas."""
    m = 1.0
    f, T_fe, good = fe_mass_transmission(m=m, element_length=0.1, dt=1e-4)
    sel = good & (f > 2.0) & (f < 40.0)
    w = 2 * np.pi * f[sel]
    T_2Z = np.abs(reflection.junction(w, ZC, m)["T_same"])
    T_478 = np.abs(ZC / (ZC + 1j * w * m))
    assert np.max(np.abs(T_fe[sel] / T_2Z - 1)) < 0.01
    assert np.max(np.abs(T_fe[sel] / T_478 - 1)) > 0.3


def test_fe_dropper_between_two_wires_matches_the_junction_coefficients():
    """FE contact + messenger strings, one dropper (k 1e5 N/m, 0.195 kg claws): the measured
    reflection and the transmissions on both wires equal the analytic junction, and at low
    frequency the 0 Hz coefficient a = 0.5673 of eqs. (4.86), (4.91)."""
    from pantocat.studies.chapter4 import fe_dropper_transmission

    f, R, T_same, T_other, good = fe_dropper_transmission(k=1e5, clamp=0.195)
    sel = good & (f > 0.5) & (f < 30.0)
    r = reflection.junction(2 * np.pi * f[sel], ZC, 0.195, ZM, 0.195, k=1e5)
    for fe, an in ((R, r["R"]), (T_same, r["T_same"]), (T_other, r["T_other"])):
        assert np.max(np.abs(fe[sel] / np.abs(an) - 1)) < 0.01
    a = reflection.zero_frequency_transmission(ZC, ZM)
    i = np.argmin(np.abs(f - 1.0))
    assert T_same[i] == pytest.approx(a, abs=1e-3) and T_other[i] == pytest.approx(a, abs=1e-3)
    assert R[i] == pytest.approx(1 - a, abs=1e-3)

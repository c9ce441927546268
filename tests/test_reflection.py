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


# ---------------------------------------------------------- masts (§4.2.3, §4.3.4)
def test_ground_support_reflects_fully_at_0Hz_and_is_a_string_network_node():
    w = 2 * np.pi * np.array([0.0, 0.5, 5.0, 50.0, 500.0])
    r = reflection.ground_support(w, ZC, k=2673.58, m=0.33)
    assert r["R"][0] == -1.0 and abs(r["R"][2]) < 0.3  # mast-like at 0 Hz, nearly transparent at 5 Hz
    assert np.allclose(reflection.ground_support(w, ZC)["T"], 1.0)  # nothing attached: transparent
    assert np.allclose(np.abs(r["R"]) ** 2 + np.abs(r["T"]) ** 2, 1.0, atol=1e-12)  # lossless (d = 0)
    net = reflection.StringNetwork()
    net.add_wire("c", 22e3, 1.35, [0.0])
    net.add_ground("c", 0.0, 2673.58)
    net.add_mass("c", 0.0, 0.33)
    V = net.velocity(w[1:], [("c", 0.0, 1.0)], "c", 0.0)  # a force F is an incident wave F / (2 Z)
    assert np.allclose(V * 2 * ZC, r["T"][1:], rtol=1e-12, atol=1e-14)


def test_string_network_dropper_is_the_junction():
    w = 2 * np.pi * np.array([0.3, 3.0, 17.0, 60.0])
    net = reflection.StringNetwork()
    net.add_wire("c", 22e3, 1.35, [5.0])
    net.add_wire("m", 16e3, 1.08, [5.0])
    net.add_link("c", 5.0, "m", 5.0, 1e5, 3.0)
    net.add_mass("c", 5.0, 0.165)
    net.add_mass("m", 5.0, 0.195)
    r = reflection.junction(w, ZC, 0.165, ZM, 0.195, k=1e5, d=3.0)
    assert np.allclose(2 * ZC * net.velocity(w, [("c", 5.0, 1.0)], "c", 5.0), r["T_same"], rtol=1e-12)
    assert np.allclose(2 * ZC * net.velocity(w, [("c", 5.0, 1.0)], "m", 5.0), r["T_other"], rtol=1e-12)
    with pytest.raises(ValueError, match="no node at x = 7"):
        net.velocity(w, [("c", 7.0, 1.0)], "c", 5.0)


def test_boundary_segment_bounce_series_is_the_exact_string_network():
    """Mast (bracket spring) at 0, dropper at L on the messenger, drop on the contact wire under the
    dropper, steady arm transparent: the closed-form bounce sum equals the network solve."""
    L, xp, c = 4.5, 2.25, np.sqrt(16e3 / 1.08)
    w = 2 * np.pi * np.linspace(0.2, 300.0, 97)
    net = reflection.StringNetwork()
    net.add_wire("c", 22e3, 1.35, [0.0, L])
    net.add_wire("m", 16e3, 1.08, [0.0, xp, L])
    net.add_ground("m", 0.0, 5e5)
    net.add_link("c", L, "m", L, 1e5)
    net.add_mass("c", L, 0.195)
    net.add_mass("m", L, 0.195)
    src = reflection.junction(w, ZC, 0.195, ZM, 0.195, k=1e5)["T_other"] / (2 * ZC)
    series = reflection.boundary_segment(w, L, xp, c, src, reflection.ground_support(w, ZM, k=5e5)["R"],
                                         reflection.junction(w, ZM, 0.195, ZC, 0.195, k=1e5)["R"])
    exact = net.velocity(w, [("c", L, 1.0)], "m", xp)
    assert np.allclose(series, exact, rtol=1e-10, atol=1e-16)


def test_bounce_levels_follow_the_0Hz_coefficients():
    L, xp, c, V0 = 4.5, 2.25, 121.716, 0.6
    Rd = -ZC / (ZC + ZM)  # messenger wave at a dropper, 0 Hz (eq. 4.87: T = Z_m / (Z_m + Z_c))
    t, lv = reflection.bounce_levels(L, xp, c, V0, -1.0, Rd, 6)
    assert np.allclose(t, np.array([2.25, 6.75, 11.25, 15.75, 20.25, 24.75]) / c)
    assert np.allclose(lv, [V0, 0.0, V0 * 0.5673, 0.0, V0 * 0.5673 ** 2, 0.0], atol=2e-5)
    # an elastic bracket: the level after the reflection is V0 (1 + R)
    _, lv2 = reflection.bounce_levels(L, xp, c, V0, -0.5, Rd, 2)
    assert lv2[1] == pytest.approx(0.5 * V0)


def test_step_response_of_a_delay_is_the_delayed_ramp():
    c, x = 120.0, 6.0
    t, v = reflection.step_response(lambda w: np.exp(-1j * w * x / c), 2.0, 5e-3, 0.2)
    assert np.max(np.abs(v - reflection.ramp_step(t - x / c, 2.0, 5e-3))) < 1e-6


def test_damped_step_response_of_a_soft_heavy_support_matches_its_ode():
    """A wave step V0 reaching a node held by a soft spring k with a heavy mass m (the §4.3.1
    steady arm): the node obeys m u'' + 2 Z u' + k u = 2 Z v_i(t).  It settles over 2 Z / k
    (34 s for 10 N/m), far beyond the FFT window: the damped transform (decay) gets it right,
    the plain one drifts."""
    from scipy.integrate import solve_ivp

    T, mu, m, k, x_src, V0, tau = 22e3, 1.35, 9.795, 10.0, 15.0, 0.6, 5e-3
    Z, c = np.sqrt(T * mu), np.sqrt(T / mu)
    net = reflection.StringNetwork()
    net.add_wire("c", T, mu, [0.0, x_src])
    net.add_ground("c", 0.0, k)
    net.add_mass("c", 0.0, m)
    H = lambda w: net.velocity(w, [("c", x_src, 1.0)], "c", 0.0)  # noqa: E731
    t, v = reflection.step_response(H, 2 * Z * V0, tau, 0.3, decay=3.0)
    t0 = x_src / c
    vi = lambda s: V0 * reflection.ramp_step(s - t0, 1.0, tau)  # noqa: E731
    sol = solve_ivp(lambda s, y: [y[1], (2 * Z * vi(s) - 2 * Z * y[1] - k * y[0]) / m], (0, t[-1]), [0.0, 0.0],
                    t_eval=t, rtol=1e-10, atol=1e-12, max_step=1e-4)
    assert np.max(np.abs(v - sol.y[1])) < 1e-4 * V0
    _, v_plain = reflection.step_response(H, 2 * Z * V0, tau, 0.3)
    assert np.max(np.abs(v_plain - sol.y[1])) > 1e-3 * V0  # wrap-around of the slow settling


def test_dropper_parameter_variations_figs_4_6_4_8():
    """Around the reinforced dropper (1 kg claws, 1e5 N/m), 50-120 Hz: the claw on the incident
    wire dominates (more mass, more reflection), a stiffer dropper passes more to the other wire
    and less along the same one, damping reflects more and transmits less on both wires; at 0 Hz
    only the tensions count (4.86)-(4.87)."""
    from pantocat.studies.chapter4 import dropper_variations

    f = np.linspace(50.0, 120.0, 141)
    for Za, Zb in ((ZC, ZM), (ZM, ZC)):
        var = dropper_variations(f, Za, Zb)
        mean = {lab: {k: np.mean(np.abs(r[k])) for k in ("R", "T_same", "T_other")} for lab, r in var.items()}
        nom = mean["nominal"]
        d = {lab: {k: mean[lab][k] - nom[k] for k in nom} for lab in mean}
        assert d["claw on the incident wire x2"]["R"] > 0.15 > abs(d["claw on the other wire x2"]["R"])
        assert d["stiffness x2"]["T_other"] > 0.1 and d["stiffness x2"]["T_same"] < -0.1
        assert d["damping 100 N s/m"]["R"] > 0 and d["damping 100 N s/m"]["T_same"] < 0
        assert d["damping 100 N s/m"]["T_other"] < 0
        T0 = [abs(r["T_same"][0]) for r in dropper_variations([1e-4], Za, Zb).values()]
        assert np.allclose(T0, reflection.zero_frequency_transmission(Za, Zb), atol=1e-8)

"""Wave reflection and transmission at a lumped mass and at a dropper (thesis chapter 4).

String waves (eq. 3.22) on wires of impedance Z = T / c = sqrt(T mu).  Velocity
amplitudes at angular frequency omega, time dependence exp(i omega t); a wave of
velocity amplitude ``V_i`` arrives on wire A from the left at a junction node:

* wire A carries the node velocity ``V_A = V_i + V_r`` (continuity, eq. 4.76) on both
  sides; the transmitted wave on A is ``V_A``;
* a lumped mass ``m_A`` sits at the node; the two half-wires pull on it with the
  shear forces of the incident, reflected and transmitted waves (eq. 4.74):
  ``i omega m_A V_A = Z_A (V_i - V_r) - Z_A V_A - F``;
* optionally a dropper (spring ``k``, damper ``d``; eq. 4.83) joins the node to a node of
  wire B (mass ``m_B``) that radiates into both halves of B:
  ``i omega m_B V_B = -2 Z_B V_B + F``, with ``F = (d + k / (i omega)) (V_A - V_B)``.

Solving these gives the reflection coefficient ``R = V_r / V_i``, the transmission on the
same wire ``T_same = V_A / V_i`` and into the other wire ``T_other = V_B / V_i`` (the
same on both sides of B), for each omega.

Two results of the thesis are checked against this (``tests/test_reflection.py``):

* the zero-frequency coefficients, eqs. (4.86)-(4.87): a rigid junction gives
  ``T_same(0) = Z_A / (Z_A + Z_B)`` (a = 0.5673 for the CW, eq. 4.91);
* eq. (4.78) for the mass alone prints ``T = Z / (Z + i omega m)``.  Solving the
  thesis's own system (4.77) gives ``T = 2 Z / (2 Z + i omega m)``: the mass is loaded
  by the impedance of *both* half-wires, 2 Z, as in the dropper's 0 Hz result.  The FE
  string with a point mass confirms the factor 2 (test and study), and so does the
  thesis's own Fig. 4.2: |R| = |T| for the 1 kg claw where omega m = 2 Z, at 55 Hz
  ("reflection takes the lead after 50 Hz"); the printed formula would put it at 27 Hz.
  The same holds for the reflection coefficient, ``R = -i omega m / (2 Z + i omega m)``.
"""

from __future__ import annotations

import numpy as np


def impedance(T: float, mu: float) -> float:
    """Wave impedance T / c = sqrt(T mu) of a string [N s/m]."""
    return float(np.sqrt(T * mu))


def junction(omega, Z_a: float, m_a: float = 0.0, Z_b: float | None = None, m_b: float = 0.0,
             k: float = 0.0, d: float = 0.0) -> dict:
    """Reflection/transmission of a wave on wire A at a node with mass ``m_a`` and a dropper.

    Parameters
    ----------
    omega : array_like, rad/s (> 0 for a dropper with k > 0; omega = 0 is the rigid limit)
    Z_a, Z_b : impedances of the wire carrying the incident wave and of the other wire
    m_a, m_b : lumped masses at the two dropper ends [kg]
    k, d : dropper stiffness [N/m] and damping [N s/m]; both 0 (or ``Z_b`` None): no dropper

    Returns
    -------
    dict with complex arrays ``R``, ``T_same``, ``T_other`` and the dropper force per unit
    incident velocity ``Z_drop`` [N s/m].
    """
    w = np.atleast_1d(np.asarray(omega, dtype=float))
    iw = 1j * w
    if Z_b is None or (k == 0.0 and d == 0.0):
        T_same = 2.0 * Z_a / (2.0 * Z_a + iw * m_a)
        zero = np.zeros_like(T_same)
        return {"R": T_same - 1.0, "T_same": T_same, "T_other": zero, "Z_drop": zero}
    with np.errstate(divide="ignore", invalid="ignore"):
        kd = d + k / iw  # dropper impedance (force per relative velocity)
    rigid = ~np.isfinite(kd)
    # 2 Z_a V_i = (2 Z_a + i w m_a) V_A + F ;  0 = (2 Z_b + i w m_b) V_B - F ;  F = kd (V_A - V_B)
    a = 2.0 * Z_a + iw * m_a
    b = 2.0 * Z_b + iw * m_b
    kd_f = np.where(rigid, 0.0, kd)
    den = a * (b + kd_f) + kd_f * b
    with np.errstate(divide="ignore", invalid="ignore"):
        VA = 2.0 * Z_a * (b + kd_f) / den
        VB = kd_f * VA / (b + kd_f)
    # rigid junction (omega -> 0 with k > 0): V_A = V_B, (a + b) V = 2 Z_a V_i
    VA = np.where(rigid, 2.0 * Z_a / (a + b), VA)
    VB = np.where(rigid, VA, VB)
    F = np.where(rigid, b * VA, kd_f * (VA - VB))
    return {"R": VA - 1.0, "T_same": VA, "T_other": VB, "Z_drop": F}


def zero_frequency_transmission(Z_a: float, Z_b: float) -> float:
    """Transmission on the same wire at 0 Hz through a dropper, eqs. (4.86)-(4.87)."""
    return Z_a / (Z_a + Z_b)


def power_balance(res: dict, Z_a: float, Z_b: float = 0.0) -> np.ndarray:
    """(reflected + transmitted power) / incident power; 1 for a lossless junction (d = 0)."""
    return (np.abs(res["R"]) ** 2 * Z_a + np.abs(res["T_same"]) ** 2 * Z_a
            + 2.0 * np.abs(res["T_other"]) ** 2 * Z_b) / Z_a

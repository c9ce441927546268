"""Tensioned Euler-Bernoulli beam element in the vertical (xz) plane.

Local DOFs ``[z1, theta1, z2, theta2]`` (vertical displacement, rotation
dz/dx) of the flexural part of eqs. (3.36)-(3.40).  The axial DOF of the thesis
element is uncoupled from the flexural ones for a straight element (§3.3.1) and
the wire tension is constant, so it is dropped here: the tension enters only
through the geometric stiffness K_g.
"""

from __future__ import annotations

import numpy as np


def mass_matrix(mu: float, length: float, rho_I: float = 0.0) -> np.ndarray:
    """Consistent mass matrix, flexural block of eq. (3.39).

    Parameters
    ----------
    mu : mass per unit length rho*A [kg/m]
    length : element length l [m]
    rho_I : rotary inertia rho*I_y [kg m] (the thesis's rho I_y terms; 0 neglects it)
    """
    l = length
    m = mu * l / 420.0 * np.array(
        [
            [156.0, 22.0 * l, 54.0, -13.0 * l],
            [22.0 * l, 4.0 * l * l, 13.0 * l, -3.0 * l * l],
            [54.0, 13.0 * l, 156.0, -22.0 * l],
            [-13.0 * l, -3.0 * l * l, -22.0 * l, 4.0 * l * l],
        ]
    )
    if rho_I:
        m = m + rho_I / (30.0 * l) * np.array(
            [
                [36.0, 3.0 * l, -36.0, 3.0 * l],
                [3.0 * l, 4.0 * l * l, -3.0 * l, -l * l],
                [-36.0, -3.0 * l, 36.0, -3.0 * l],
                [3.0 * l, -l * l, -3.0 * l, 4.0 * l * l],
            ]
        )
    return m


def stiffness_matrix(EI: float, tension: float, length: float) -> np.ndarray:
    """Elastic + geometric stiffness, flexural block of eq. (3.40).

    ``K = K_F + K_g`` with ``K_g = T/(30 l) [[36, 3l, -36, 3l], [3l, 4l^2, -3l, -l^2], ...]``.
    """
    l = length
    ke = EI / l**3 * np.array(
        [
            [12.0, 6.0 * l, -12.0, 6.0 * l],
            [6.0 * l, 4.0 * l * l, -6.0 * l, 2.0 * l * l],
            [-12.0, -6.0 * l, 12.0, -6.0 * l],
            [6.0 * l, 2.0 * l * l, -6.0 * l, 4.0 * l * l],
        ]
    )
    kg = tension / (30.0 * l) * np.array(
        [
            [36.0, 3.0 * l, -36.0, 3.0 * l],
            [3.0 * l, 4.0 * l * l, -3.0 * l, -l * l],
            [-36.0, -3.0 * l, 36.0, -3.0 * l],
            [3.0 * l, -l * l, -3.0 * l, 4.0 * l * l],
        ]
    )
    return ke + kg


def distributed_load(q: float, length: float) -> np.ndarray:
    """Consistent nodal load of a uniform load q [N/m] (e.g. gravity -mu g)."""
    l = length
    return q * np.array([l / 2.0, l * l / 12.0, l / 2.0, -l * l / 12.0])


def hermite(xi, length: float) -> np.ndarray:
    """Cubic Hermite shape functions N(xi), xi in [0, 1]; shape (..., 4).

    ``z(x) = N . [z1, theta1, z2, theta2]``; the same functions distribute a point
    load F at xi to the consistent nodal forces ``N^T F``.
    """
    xi = np.asarray(xi, dtype=float)
    xi2 = xi * xi
    xi3 = xi2 * xi
    return np.stack(
        [
            1.0 - 3.0 * xi2 + 2.0 * xi3,
            length * (xi - 2.0 * xi2 + xi3),
            3.0 * xi2 - 2.0 * xi3,
            length * (xi3 - xi2),
        ],
        axis=-1,
    )

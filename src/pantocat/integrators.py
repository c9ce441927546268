"""Time integration: Newmark (beta, gamma) and HHT-alpha, one module.

Both schemes are settings of one one-step algorithm on

    M a + C v + K q + g(q) = f(t)                                   (3.45)

with an optional nonlinear internal force g (the slack-dropper correction).
HHT-alpha (Hilber, Hughes & Taylor 1977; thesis eqs. (3.58)-(3.68)) writes the
balance at the shifted time t_{n+1+alpha}:

    M a_{n+1} + (1+alpha) [C v + K q + g(q)]_{n+1} - alpha [C v + K q + g(q)]_n
        = (1+alpha) f_{n+1} - alpha f_n                              (3.59)

with the Newmark approximations (3.47)

    q_{n+1} = q_n + dt v_n + dt^2 [(1/2 - beta) a_n + beta a_{n+1}]
    v_{n+1} = v_n + dt [(1 - gamma) a_n + gamma a_{n+1}]

alpha = 0 is the Newmark family (3.47)-(3.53); HHT uses alpha in [-1/3, 0] with
beta = (1 - alpha)^2 / 4 and gamma = 1/2 - alpha (3.67)-(3.68).  (The thesis prints
the K-term of (3.60) with dt^2 (1-alpha)^2/2; with beta of (3.67) it is
(1+alpha) beta dt^2 K, as used here.)

Accuracy and stability (linear systems): average acceleration Newmark
(beta = 1/4, gamma = 1/2) is second order, unconditionally stable and
non-dissipative (it conserves the energy of an undamped system); HHT-alpha is
second order and unconditionally stable for alpha in [-1/3, 0], with the
spectral radius at omega dt -> infinity equal to (1 + alpha) / (1 - alpha).
Newmark with gamma > 1/2 dissipates but is only first order.

The iteration matrix S = M + (1+alpha) gamma dt C + (1+alpha) beta dt^2 K (3.60)
is constant: it is factorized once per dt (LAPACK banded Cholesky, ``dpbtrf`` /
``dpbtrs``; measured faster than SuperLU for the catenary's narrow band, see
README) and every step costs one banded solve, one sparse product with [K | C] and one
dense product (dgemm) that applies the correctors and forms the next step's HHT-weighted
vectors (state rows in two buffers used in turn).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.linalg import blas, lapack

from .errors import SolverError, ValidationError

_ddot = blas.ddot


def _gemm_rows(B_t: np.ndarray, X: np.ndarray, out: np.ndarray) -> None:
    """out := B X for C-ordered row blocks X (k x n) and out (m x n), B_t = B^T Fortran-ordered.

    BLAS dgemm on the transposed (Fortran-ordered) views writes ``out`` in place: one pass
    over the state, no temporaries (``np.dot(B, X, out=out)`` is slower for these shapes).
    """
    blas.dgemm(1.0, X.T, B_t, c=out.T, overwrite_c=1)


def _gemm_rows_checked() -> bool:
    X, B = np.arange(8.0).reshape(2, 4), np.array([[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]])
    out = np.zeros((3, 4))
    _gemm_rows(np.asfortranarray(B.T), X, out)
    return bool(np.array_equal(out, B @ X))


if not _gemm_rows_checked():  # pragma: no cover - a SciPy whose dgemm copied the output

    def _gemm_rows(B_t, X, out):  # noqa: F811
        np.dot(B_t.T, X, out=out)

try:  # y += A x into a preallocated y (the public `A @ x` allocates; this is the hot loop)
    from scipy.sparse._sparsetools import csr_matvec as _sparsetools_csr_matvec

    def _csr_matvec(A, x, y):
        _sparsetools_csr_matvec(A.shape[0], A.shape[1], A.indptr, A.indices, A.data, x, y)

except ImportError:  # pragma: no cover - private SciPy API moved

    def _csr_matvec(A, x, y):
        y += A @ x


@dataclass(frozen=True)
class Scheme:
    """Parameters of the one-step scheme: HHT shift ``alpha`` and Newmark ``beta``, ``gamma``."""

    name: str
    alpha: float
    beta: float
    gamma: float

    @staticmethod
    def newmark(beta: float = 0.25, gamma: float = 0.5) -> "Scheme":
        """Newmark family (3.47); default average acceleration (beta = 1/4, gamma = 1/2)."""
        problems = []
        if not gamma >= 0.5:
            problems.append(f"gamma: must be >= 1/2 (eq. 3.55), got {gamma:g}")
        if not beta >= 0.25 * (gamma + 0.5) ** 2 - 1e-15:
            problems.append(
                f"beta: must be >= (gamma + 1/2)^2 / 4 = {0.25 * (gamma + 0.5) ** 2:g} for unconditional "
                f"stability (eqs. 3.54, 3.56), got {beta:g}"
            )
        if problems:
            raise ValidationError(problems, "Newmark scheme")
        return Scheme("newmark", 0.0, float(beta), float(gamma))

    @staticmethod
    def hht(alpha: float = -0.1) -> "Scheme":
        """HHT-alpha with beta = (1-alpha)^2/4, gamma = 1/2 - alpha (3.67); alpha in [-1/3, 0] (3.68)."""
        if not (isinstance(alpha, (int, float)) and -1.0 / 3.0 - 1e-12 <= alpha <= 0.0):
            raise ValidationError([f"alpha: must lie in [-1/3, 0] (eq. 3.68), got {alpha!r}"], "HHT scheme")
        alpha = float(alpha)
        return Scheme("hht", alpha, (1.0 - alpha) ** 2 / 4.0, 0.5 - alpha)

    @staticmethod
    def from_name(name: str, alpha: float = -0.1) -> "Scheme":
        """``'hht'`` (with alpha) or ``'newmark'`` (average acceleration)."""
        key = str(name).strip().lower()
        if key == "hht":
            return Scheme.hht(alpha)
        if key == "newmark":
            return Scheme.newmark()
        raise ValidationError([f"scheme: must be 'hht' or 'newmark', got {name!r}"], "integrator")

    # -- linear analysis (used by the tests and the docs) ------------------------------------------
    def amplification_matrix(self, omega_dt: float, xi: float = 0.0) -> np.ndarray:
        """3x3 amplification matrix of one step on the SDOF a + 2 xi w v + w^2 q = 0.

        State ``(q, dt v, dt^2 a)``; built by stepping the three unit states.
        """
        w = omega_dt  # dt = 1
        A = np.zeros((3, 3))
        al, be, ga = self.alpha, self.beta, self.gamma
        c, k = 2.0 * xi * w, w * w
        s = 1.0 + (1.0 + al) * ga * c + (1.0 + al) * be * k
        for j in range(3):
            q, v, a = np.eye(3)[j]
            qs = q + v + (0.5 - be) * a
            vs = v + (1.0 - ga) * a
            rhs = -(1.0 + al) * (c * vs + k * qs) + al * (c * v + k * q)
            a1 = rhs / s
            A[:, j] = (qs + be * a1, vs + ga * a1, a1)
        return A

    def spectral_radius(self, omega_dt: float, xi: float = 0.0) -> float:
        """Spectral radius rho of the amplification matrix, eq. (3.65)."""
        return float(np.max(np.abs(np.linalg.eigvals(self.amplification_matrix(omega_dt, xi)))))

    @property
    def rho_infinity(self) -> float:
        """Spectral radius for omega dt -> infinity: (1 + alpha)/(1 - alpha) for HHT."""
        return self.spectral_radius(1e8)


class BandedSPD:
    """Symmetric positive definite sparse matrix factorized in LAPACK banded form.

    The half-bandwidth comes from the sparsity pattern (the catenary's DOF numbering
    keeps it independent of the line length).
    """

    def __init__(self, A: sp.spmatrix, what: str = "matrix"):
        A = sp.csr_matrix(A)
        n = A.shape[0]
        coo = A.tocoo()
        upper = coo.col >= coo.row
        r, c, v = coo.row[upper], coo.col[upper], coo.data[upper]
        kd = int((c - r).max()) if len(r) else 0
        ab = np.zeros((kd + 1, n))
        np.add.at(ab, (kd + r - c, c), v)
        cb, info = lapack.dpbtrf(ab, lower=0)
        if info != 0:
            raise SolverError(f"{what} is not positive definite (LAPACK dpbtrf info={info})")
        self.n, self.kd, self._cb = n, kd, cb

    def solve(self, b: np.ndarray) -> np.ndarray:
        x, info = lapack.dpbtrs(self._cb, b, lower=0)
        if info != 0:  # pragma: no cover - only on bad arguments
            raise SolverError(f"banded solve failed (info={info})")
        return x

    def solve_inplace(self, b: np.ndarray) -> None:
        """b := A^{-1} b for a contiguous float64 vector b (no allocation)."""
        x, info = lapack.dpbtrs(self._cb, b, lower=0, overwrite_b=1)
        if info != 0:  # pragma: no cover
            raise SolverError(f"banded solve failed (info={info})")
        if x is not b and not np.shares_memory(x, b):  # pragma: no cover - LAPACK wrapper copied
            b[:] = x


class Integrator:
    """Newmark / HHT-alpha stepper with a constant, once-factorized iteration matrix.

    Parameters
    ----------
    M, C, K : sparse (n x n) symmetric matrices
    dt : time step [s]
    scheme : :class:`Scheme`
    q0, v0 : initial displacement and velocity (default 0)
    f0 : initial external force (dense, default 0); a0 follows from eq. (3.61)
    nonlinear : optional internal-force correction g(q) with the protocol of
        :class:`pantocat.catenary.dropper.TensionOnlyLinks` (``bind``, ``add_previous``,
        ``correct``, ``get_state``, ``set_state``)

    ``step`` advances exactly one step; loops live with the caller.  Time is
    ``t0 + n dt`` (never a running sum).
    """

    def __init__(self, M, C, K, dt, scheme: Scheme, q0=None, v0=None, f0=None, nonlinear=None, t0=0.0):
        if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0):
            raise ValidationError([f"dt: must be a positive finite time step [s], got {dt!r}"], "integrator")
        self.M = sp.csr_matrix(M)
        self.C = sp.csr_matrix(C)
        self.K = sp.csr_matrix(K)
        n = self.M.shape[0]
        self.n = n
        self.scheme = scheme
        self.nonlinear = nonlinear
        self.t0 = float(t0)
        self.steps = 0
        # Two state buffers of six rows (-w_q, -w_v, q, v, a, work) used in turn: a step reads
        # one and writes the next with a single BLAS product (see ``step``); the work row
        # holds the right-hand side, then a_{n+1}.
        self._Y = np.zeros((6, n))
        self._Ynext = np.zeros((6, n))
        self._w_ok = False  # rows 0-1 of _Y hold -w of its state (q, v, a)
        self._views: dict[int, list] = {}  # read-only row views per buffer (see _row)
        if q0 is not None:
            self._Y[2] = q0
        if v0 is not None:
            self._Y[3] = v0
        # [K | C] stacked: one sparse product per step gives K w_q + C w_v
        self._KC = sp.hstack([self.K, self.C], format="csr")
        self._KC.sort_indices()
        self._f_prev_idx: tuple = ()  # sparse force of the previous step (index, value) pairs
        self._f_prev_val: tuple = ()
        self._dense_f_prev = None if f0 is None else np.array(f0, dtype=float)
        self._factor_cache: dict[float, BandedSPD] = {}
        self._t_at_dt = self.t0
        self.steps_at_dt = 0
        self.dt = None
        self.set_dt(dt)
        # initial acceleration, eq. (3.61)
        r = -(self.K @ self.q + self.C @ self.v)
        if f0 is not None:
            r += f0
        if nonlinear is not None:
            r -= nonlinear.force(self.q)
        self._Y[4] = BandedSPD(self.M, "mass matrix").solve(r) if np.any(r) else 0.0

    # state rows: read-only views of the current buffer (assigning through the property
    # copies into it); valid until the next step
    def _row(self, i: int) -> np.ndarray:
        views = self._views.get(id(self._Y))
        if views is None:  # once per buffer: read-only views of its rows
            views = self._views[id(self._Y)] = [self._Y[k] for k in range(6)]
            for view in views:
                view.flags.writeable = False
        return views[i]

    def _set_row(self, i: int, value) -> None:
        self._Y[i] = value
        self._w_ok = False

    q = property(lambda self: self._row(2), lambda self, v: self._set_row(2, v))
    v = property(lambda self: self._row(3), lambda self, v: self._set_row(3, v))
    a = property(lambda self: self._row(4), lambda self, v: self._set_row(4, v))

    # -- set-up -----------------------------------------------------------------------------------
    def set_dt(self, dt: float) -> None:
        """Set the step size; the iteration matrix (3.60) is factorized once per distinct dt."""
        dt = float(dt)
        if not (math.isfinite(dt) and dt > 0):
            raise ValidationError([f"dt: must be a positive finite time step [s], got {dt!r}"], "integrator")
        if self.dt == dt:
            return
        al, be, ga = self.scheme.alpha, self.scheme.beta, self.scheme.gamma
        if dt not in self._factor_cache:
            S = self.M + (1.0 + al) * ga * dt * self.C + (1.0 + al) * be * dt * dt * self.K
            self._factor_cache[dt] = BandedSPD(S, "iteration matrix S (3.60)")
        self._S = self._factor_cache[dt]
        if self.dt is not None:
            self._t_at_dt = self.t
        self.steps_at_dt = 0
        self.dt = dt
        c1, c2 = dt * dt * (0.5 - be), dt * (1.0 - ga)
        #: q* = cq . (q, v, a), eq. (3.51)/(3.62)
        self.cq = np.array([1.0, dt, c1])
        # -w = -[(1+al) q* - al q ; (1+al) v* - al v] as combinations of (q, v, a)
        self._Aw = -np.array([[1.0, (1.0 + al) * dt, (1.0 + al) * c1], [0.0, 1.0, (1.0 + al) * c2]])
        # new state (q, v, a)_{n+1} from (q, v, a, a_{n+1}), eqs. (3.53)/(3.64)
        Cn = np.array([[1.0, dt, c1, be * dt * dt], [0.0, 1.0, c2, ga * dt], [0.0, 0.0, 0.0, 1.0]])
        # one product gives the new state and the next step's -w from (q, v, a, a_{n+1}):
        # rows (-w_q, -w_v, q, v, a)_{n+1} = [Aw Cn; Cn] (q, v, a, a_{n+1})_n
        # (a sixth, zero row clears the next buffer's work row in the same pass)
        self._Bt = np.asfortranarray(np.vstack([self._Aw @ Cn, Cn, np.zeros((1, 4))]).T)
        self._w_ok = False
        if self.nonlinear is not None:
            self.nonlinear.bind(self)

    @property
    def t(self) -> float:
        """Current time t0 + n dt (piecewise when dt changes)."""
        return self._t_at_dt + self.steps_at_dt * self.dt

    def solve(self, b: np.ndarray) -> np.ndarray:
        """Apply S^{-1} (vector or matrix right-hand side)."""
        return self._S.solve(b)

    # -- stepping ---------------------------------------------------------------------------------
    def _update_w(self) -> None:
        """Rows 0-1: -w = -[(1+al) q* - al q ; (1+al) v* - al v] of the current state (if stale)."""
        if not self._w_ok:
            np.dot(self._Aw, self._Y[2:5], out=self._Y[0:2])
            self._w_ok = True

    def step(self, f_idx=None, f_val=None, f_dense=None) -> None:
        """Advance one step with the external force at t_{n+1}.

        The force is given sparse (``f_idx``, ``f_val``: sequences of DOF indices and
        values, e.g. a point load spread by the Hermite functions of one element; repeated
        indices add up) and/or dense (``f_dense``).

        This is the hot loop: the right-hand side is one sparse product with [K | C] on
        the HHT-weighted vectors left by the previous step, then one banded solve, the
        slack correction, and one dense product (dgemm) for the correctors and the next
        step's weighted vectors, written into the other state buffer.
        """
        al = self.scheme.alpha
        Y = self._Y
        if not self._w_ok:  # after set-up, set_dt or an assignment; else left by the last step
            self._update_w()
        rhs = Y[5]  # zero: cleared by the previous step's product, or at set-up / set_state
        _csr_matvec(self._KC, Y[0:2].reshape(-1), rhs)  # rhs = -(K w_q + C w_v)
        # external forces (1+al) f_{n+1} - al f_n
        if f_idx is not None:
            for i, fv in zip(f_idx, f_val):
                rhs[i] += (1.0 + al) * fv
        if f_dense is not None:
            rhs += (1.0 + al) * f_dense
        if al:
            for i, fv in zip(self._f_prev_idx, self._f_prev_val):
                rhs[i] -= al * fv
            if self._dense_f_prev is not None:
                rhs -= al * self._dense_f_prev
        X = Y[2:6]  # (q, v, a, rhs)
        if self.nonlinear is not None:
            self.nonlinear.add_previous(rhs, al)
        self._S.solve_inplace(rhs)  # rhs := a_{n+1} of the linear step
        if self.nonlinear is not None:
            self.nonlinear.correct(X, rhs)  # in place: slack-dropper correction
        if not math.isfinite(_ddot(rhs, rhs)):
            raise SolverError(f"non-finite state at t = {self.t + self.dt:.6g} s")
        # correctors (3.53)/(3.64) and the next step's -w in one BLAS product into the other
        # buffer: rows (-w_q, -w_v, q, v, a, 0)_{n+1} = B (q, v, a, a_{n+1})_n, B = [Aw Cn; Cn; 0]
        Z = self._Ynext
        _gemm_rows(self._Bt, X, Z)
        self._Y, self._Ynext = Z, Y
        self._w_ok = True
        if f_idx is None:
            self._f_prev_idx, self._f_prev_val = (), ()
        else:
            self._f_prev_idx, self._f_prev_val = tuple(f_idx), tuple(f_val)
        self._dense_f_prev = None if f_dense is None else np.array(f_dense, dtype=float)
        self.steps += 1
        self.steps_at_dt += 1

    # -- state ------------------------------------------------------------------------------------
    def get_state(self) -> dict:
        """Whole integrator state, copied (for FMU get/set state)."""
        self._update_w()  # the next step's -w is part of the state (bitwise restarts)
        st = {
            "w": self._Y[0:2].copy(),
            "q": self._Y[2].copy(),
            "v": self._Y[3].copy(),
            "a": self._Y[4].copy(),
            "f_prev_idx": np.array(self._f_prev_idx, dtype=np.intp),
            "f_prev_val": np.array(self._f_prev_val, dtype=float),
            "f_prev_dense": None if self._dense_f_prev is None else self._dense_f_prev.copy(),
            "steps": self.steps,
            "steps_at_dt": self.steps_at_dt,
            "t_at_dt": self._t_at_dt,
            "dt": self.dt,
        }
        if self.nonlinear is not None:
            st["nonlinear"] = self.nonlinear.get_state()
        return st

    def set_state(self, st: dict) -> None:
        self.set_dt(st["dt"])  # factorization (cached); time restored below
        self._Y[2] = st["q"]
        self._Y[3] = st["v"]
        self._Y[4] = st["a"]
        self._Y[5] = 0.0  # the work row (right-hand side) starts each step at zero
        w = st.get("w")
        if w is not None and np.shape(w) == (2, self.n):
            self._Y[0:2] = w
            self._w_ok = True
        else:
            self._w_ok = False
        self._f_prev_idx = tuple(int(i) for i in st["f_prev_idx"])
        self._f_prev_val = tuple(float(f) for f in st["f_prev_val"])
        fd = st.get("f_prev_dense")
        self._dense_f_prev = None if fd is None else np.array(fd, dtype=float)
        self.steps = int(st["steps"])
        self.steps_at_dt = int(st["steps_at_dt"])
        self._t_at_dt = float(st["t_at_dt"])
        if self.nonlinear is not None and "nonlinear" in st:
            self.nonlinear.set_state(st["nonlinear"])

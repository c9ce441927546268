"""Flexural waves on a tensioned wire: dispersion, modal solution, arrival times.

Thesis chapter 3.  The wire is a tensioned Euler-Bernoulli beam (3.25)

    mu z_tt - T z_xx + EI z_xxxx = f(x, t)

with the dispersion relation (3.26)

    EI k^4 + T k^2 - mu omega^2 = 0,   omega(k) = k sqrt((T + EI k^2) / mu).

Two speeds belong to one frequency:

* the **phase velocity** c_phi = omega / k (3.27); as a function of the
  frequency it is eq. (3.69), c_phi = sqrt((T + sqrt(T^2 + 16 mu EI pi^2 f^2)) / (2 mu));
  the carrier (zero crossings, phase at f) of a wave moves with it;
* the **group velocity** c_g = d omega / d k (3.28) = (T + 2 EI k^2) / (mu c_phi);
  eliminating k with EI k^2 = mu c_phi^2 - T gives it at the frequency f:

      c_g(f) = 2 c_phi(f) - T / (mu c_phi(f))                     (derived here)

  The envelope (energy) of a narrow-band wave moves with it.  For a string
  (EI = 0) both equal sqrt(T / mu) (3.22); for EI > 0, c_g > c_phi.

Note on the thesis's Table 3.2: it measures the delay of the spectrogram (STFT
magnitude) at f, i.e. the delay of the *envelope*, and compares it with the
*phase* velocity of (3.69).  The envelope delay measures c_g, not c_phi:
with T 22 kN, mu 1.35 kg/m, EI 179 N m^2 the two are 128.16 / 129.15 m/s at
20 Hz, 130.63 / 136.50 at 50 Hz and 138.00 / 157.92 at 100 Hz (the 100 Hz gap
is 14 %).  :func:`arrival_time_envelope` measures the envelope delay,
:func:`arrival_time_phase` the carrier delay.

Numerical dispersion (for choosing mesh and step): :func:`fe_omega_of_k`
(Bloch waves of the cubic-Hermite mesh with consistent mass) and
:func:`newmark_omega` (average-acceleration Newmark: a harmonic of frequency
omega is carried by the mesh wave of frequency (2/dt) tan(omega dt / 2), i.e.
period error ~ (omega dt)^2 / 12).

Plain numpy / scipy; SI units; frequencies f in Hz, omega in rad/s.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import signal as _sig

__all__ = [
    "omega_of_k",
    "k_of_omega",
    "k_of_f",
    "phase_velocity_k",
    "phase_velocity_f",
    "group_velocity_k",
    "group_velocity_f",
    "string_speed",
    "natural_frequencies_ss",
    "modal_acceleration",
    "fe_omega_of_k",
    "newmark_omega",
    "scheme_omega",
    "discrete_velocities_f",
    "bandpass_taps",
    "bandpass",
    "envelope",
    "arrival_time_envelope",
    "envelope_delay",
    "arrival_delay_xcorr",
    "phase_at",
    "arrival_time_phase",
    "phase_delays_chain",
    "hann_burst",
]


# ------------------------------------------------------------------------------------------------
# dispersion relation
# ------------------------------------------------------------------------------------------------
def string_speed(T, mu):
    """Wave speed of the string, sqrt(T / mu), eq. (3.22)."""
    return np.sqrt(np.asarray(T, dtype=float) / mu)


def omega_of_k(k, T, mu, EI):
    """Angular frequency of the wavenumber k, from eq. (3.26): omega = k sqrt((T + EI k^2)/mu)."""
    k = np.asarray(k, dtype=float)
    return k * np.sqrt((T + EI * k * k) / mu)


def k_of_omega(omega, T, mu, EI):
    """Propagating wavenumber k >= 0 of the angular frequency omega (real root of (3.26)).

    k^2 = 2 mu omega^2 / (T + sqrt(T^2 + 4 EI mu omega^2))  (cancellation-free; EI = 0 allowed).
    """
    w2 = np.asarray(omega, dtype=float) ** 2
    return np.sqrt(2.0 * mu * w2 / (T + np.sqrt(T * T + 4.0 * EI * mu * w2)))


def k_of_f(f, T, mu, EI):
    """Propagating wavenumber of the frequency f [Hz]."""
    return k_of_omega(2.0 * np.pi * np.asarray(f, dtype=float), T, mu, EI)


def phase_velocity_k(k, T, mu, EI):
    """Phase velocity omega/k = sqrt((T + EI k^2)/mu), eq. (3.27)."""
    k = np.asarray(k, dtype=float)
    return np.sqrt((T + EI * k * k) / mu)


def phase_velocity_f(f, T, mu, EI):
    """Phase velocity at the frequency f [Hz], eq. (3.69).

    c_phi = sqrt((T + sqrt(T^2 + 16 mu EI pi^2 f^2)) / (2 mu)).
    """
    f = np.asarray(f, dtype=float)
    return np.sqrt((T + np.sqrt(T * T + 16.0 * mu * EI * np.pi**2 * f * f)) / (2.0 * mu))


def group_velocity_k(k, T, mu, EI):
    """Group velocity d omega / d k, eq. (3.28).

    c_g = EI k^2 / (sqrt(mu) sqrt(T + EI k^2)) + c_phi = (T + 2 EI k^2) / (mu c_phi).
    """
    k = np.asarray(k, dtype=float)
    cp = phase_velocity_k(k, T, mu, EI)
    return (T + 2.0 * EI * k * k) / (mu * cp)


def group_velocity_f(f, T, mu, EI):
    """Group velocity d omega / d k at the frequency f [Hz].

    From (3.28) with EI k^2 = mu c_phi^2 - T (the dispersion relation written
    with c_phi = omega / k):  c_g = 2 c_phi - T / (mu c_phi),  c_phi of eq. (3.69).
    """
    cp = phase_velocity_f(f, T, mu, EI)
    return 2.0 * cp - T / (mu * cp)


# ------------------------------------------------------------------------------------------------
# modal solution of the simply supported tensioned beam (section 3.2)
# ------------------------------------------------------------------------------------------------
def natural_frequencies_ss(n_modes, L, T, mu, EI, angular: bool = False):
    """First n_modes natural frequencies of the simply supported tensioned beam, eq. (3.34).

    omega_j = (j pi / L) sqrt(T/mu + (j pi / L)^2 EI / mu), j = 1..n_modes (k_j = j pi / L, (3.30)).
    Returns f_j = omega_j / (2 pi) in Hz, or omega_j [rad/s] with ``angular=True``.
    """
    k = np.arange(1, int(n_modes) + 1) * np.pi / L
    w = omega_of_k(k, T, mu, EI)
    return w if angular else w / (2.0 * np.pi)


def modal_acceleration(x_force, x_meas, t, L, T, mu, EI, P, n_modes=650):
    """Acceleration at x_meas of the simply supported tensioned beam, eqs. (3.32)-(3.33).

    y_tt(x_meas, t) = sum_j A_j omega_j^2 sin(j pi x_force / L) sin(j pi x_meas / L) cos(omega_j t),
    A_j = (2 P / L) / (EI (j pi/L)^4 + T (j pi/L)^2),  omega_j of (3.34).

    This is the exact modal response to a *step* load P [N] switched on at t = 0 at
    x_force (beam at rest): each mode obeys q_j'' + omega_j^2 q_j = 2 P sin(k_j x_force)/(mu L),
    q_j = A_j sin(k_j x_force) (1 - cos omega_j t).  (A_j omega_j^2 = 2 P / (mu L).)
    The thesis (Table 3.1) uses P = -180 N, x_force = 95 m, x_meas = 135 m and 650 modes.

    ``t`` array-like [s]; returns an array of the same shape [m/s^2].
    """
    return _modal_step_response(x_force, x_meas, t, L, T, mu, EI, P, n_modes, derivative=2)


def modal_velocity(x_force, x_meas, t, L, T, mu, EI, P, n_modes=650):
    """Velocity at x_meas for the step load of :func:`modal_acceleration` (the time integral of
    eq. (3.32)): y_t = sum_j A_j omega_j sin(k_j x_force) sin(k_j x_meas) sin(omega_j t)."""
    return _modal_step_response(x_force, x_meas, t, L, T, mu, EI, P, n_modes, derivative=1)


def _modal_step_response(x_force, x_meas, t, L, T, mu, EI, P, n_modes, derivative):
    t = np.asarray(t, dtype=float)
    j = np.arange(1, int(n_modes) + 1)
    k = j * np.pi / L
    w = omega_of_k(k, T, mu, EI)
    A = (2.0 * P / L) / (EI * k**4 + T * k**2)
    amp = A * w**derivative * np.sin(k * x_force) * np.sin(k * x_meas)
    time_fn = np.cos if derivative == 2 else np.sin
    out = np.zeros(t.size)
    tf = t.ravel()
    # chunk over time to bound memory (n_modes x chunk)
    chunk = max(1, 2_000_000 // max(1, len(j)))
    for s in range(0, tf.size, chunk):
        out[s : s + chunk] = time_fn(np.outer(tf[s : s + chunk], w)) @ amp
    return out.reshape(t.shape)


# ------------------------------------------------------------------------------------------------
# numerical dispersion (to choose element length and time step)
# ------------------------------------------------------------------------------------------------
def fe_omega_of_k(k, h, T, mu, EI, rho_I: float = 0.0):
    """Angular frequency of the Bloch wave exp(i k x) on a uniform mesh of cubic Hermite
    tensioned-beam elements of length h with consistent mass (acoustic branch), k in [0, pi/h].

    Uses the element matrices of :mod:`pantocat.fem.beam` (eqs. (3.39)-(3.40)); compare with
    :func:`omega_of_k` for the mesh dispersion error.
    """
    from scipy.linalg import eigh

    from .fem import beam

    Ke = beam.stiffness_matrix(EI, T, h)
    Me = beam.mass_matrix(mu, h, rho_I)
    ks = np.atleast_1d(np.asarray(k, dtype=float))
    out = np.empty(ks.shape)
    for i, kk in enumerate(ks.ravel()):
        e = np.exp(1j * kk * h)

        def cell(A):
            return A[:2, :2] + A[2:, 2:] + A[:2, 2:] * e + A[2:, :2] / e

        w2 = eigh(cell(Ke), cell(Me), eigvals_only=True)
        out.ravel()[i] = math.sqrt(max(w2[0], 0.0))
    return out.reshape(np.shape(k)) if np.ndim(k) else float(out[0])


def newmark_omega(omega, dt):
    """Frequency of the undamped mode that carries a harmonic omega through average-acceleration
    Newmark (trapezoidal rule): (2/dt) tan(omega dt / 2) = omega (1 + (omega dt)^2/12 + ...).

    (Equivalently, a mode of frequency w is integrated with the frequency (2/dt) atan(w dt/2):
    the period elongation (w dt)^2/12.)
    """
    omega = np.asarray(omega, dtype=float)
    return 2.0 / dt * np.tan(0.5 * omega * dt)


def _algorithmic_frequency(w, dt, alpha):
    """omega_bar = arg(principal eigenvalue)/dt of one HHT-alpha step (beta = (1-alpha)^2/4,
    gamma = 1/2 - alpha) on the undamped SDOF q'' + w^2 q = 0
    (:meth:`pantocat.integrators.Scheme.algorithmic_frequency`)."""
    from .integrators import Scheme

    return Scheme.hht(alpha).algorithmic_frequency(w * dt) / dt


def scheme_omega(omega, dt, alpha: float = 0.0):
    """Mode frequency w whose time-discrete frequency equals the drive frequency omega.

    A harmonic drive at omega excites, through the one-step scheme, the mesh wave of mode
    frequency w with omega_bar(w) = omega.  ``alpha = 0``: average-acceleration Newmark,
    closed form :func:`newmark_omega`; ``alpha`` in [-1/3, 0): HHT-alpha (3.67), solved
    numerically from the amplification matrix.  (omega dt < pi.)
    """
    if alpha == 0.0:
        return float(newmark_omega(omega, dt))
    from scipy.optimize import brentq

    w0 = float(newmark_omega(omega, dt))
    return brentq(lambda w: _algorithmic_frequency(w, dt, alpha) - omega, 0.5 * omega, 4.0 * w0, xtol=1e-12 * omega)


def discrete_velocities_f(f, T, mu, EI, h=None, dt=None, alpha: float = 0.0, rel_step: float = 1e-4):
    """Phase and group velocity at f [Hz] of the *discrete* model: cubic-Hermite mesh of element
    length h (None: exact in space) and time step dt (None: exact in time) of average-acceleration
    Newmark (``alpha = 0``) or HHT-alpha.

    A steady harmonic of frequency omega travels on the mesh wave k with
    omega_fe(k) = scheme_omega(omega, dt, alpha); c_phi = omega / k, c_g = d omega / d k.
    (HHT also damps the wave; only its speed is returned.)  Returns (c_phi, c_g) as floats.
    """
    from scipy.optimize import brentq

    def k_num(w):
        w_eff = w if dt is None else scheme_omega(w, dt, alpha)
        k0 = float(k_of_omega(w_eff, T, mu, EI))
        if h is None:
            return k0
        hi = math.pi / h * (1 - 1e-9)
        return brentq(lambda kk: fe_omega_of_k(kk, h, T, mu, EI) - w_eff, 0.5 * k0, min(2.0 * k0, hi), xtol=1e-14)

    w = 2.0 * math.pi * float(f)
    dw = rel_step * w
    cp = w / k_num(w)
    cg = 2.0 * dw / (k_num(w + dw) - k_num(w - dw))
    return cp, cg


# ------------------------------------------------------------------------------------------------
# signals: excitation, band-pass, envelope
# ------------------------------------------------------------------------------------------------
def hann_burst(t, f0, n_cycles, amplitude=1.0, t0=0.0):
    """Hann-windowed sine tone burst: A sin(2 pi f0 (t - t0)) sin^2(pi (t - t0) f0 / n_cycles)
    for t0 <= t <= t0 + n_cycles / f0, zero elsewhere (smooth: C^1 start and end)."""
    t = np.asarray(t, dtype=float)
    s = t - t0
    d = n_cycles / f0
    on = (s >= 0) & (s <= d)
    return np.where(on, amplitude * np.sin(2 * np.pi * f0 * s) * np.sin(np.pi * s / d) ** 2, 0.0)


def bandpass_taps(fs, f0, bandwidth=None, numtaps=None, method: str = "firwin"):
    """Linear-phase FIR band-pass around f0 (Appendix D: equiripple, ``method="remez"``;
    default a Kaiser-window design ``"firwin"``, which never fails to converge).

    bandwidth : pass band width [Hz] (default 0.5 f0: f0 +- 25 %)
    numtaps : odd number of taps (default ~ 4 fs / bandwidth, i.e. a transition band of
        about bandwidth / 2)
    """
    if bandwidth is None:
        bandwidth = 0.5 * f0
    f1, f2 = f0 - 0.5 * bandwidth, f0 + 0.5 * bandwidth
    if not (0 < f1 < f2 < 0.5 * fs):
        raise ValueError(f"band [{f1:g}, {f2:g}] Hz must lie inside (0, fs/2 = {0.5 * fs:g}) Hz")
    if numtaps is None:
        numtaps = int(4.0 * fs / bandwidth)
    numtaps = int(numtaps) | 1  # odd: type-I linear phase
    if method == "firwin":
        return _sig.firwin(numtaps, [f1, f2], pass_zero=False, window=("kaiser", 8.0), fs=fs)
    if method == "remez":
        tw = 0.5 * bandwidth
        bands = [0.0, max(f1 - tw, 1e-6 * fs), f1, f2, min(f2 + tw, 0.5 * fs), 0.5 * fs]
        return _sig.remez(numtaps, bands, [0.0, 1.0, 0.0], fs=fs)
    raise ValueError(f"method must be 'firwin' or 'remez', got {method!r}")


def bandpass(x, fs, f0, bandwidth=None, numtaps=None, method: str = "firwin"):
    """Zero-phase band-pass of x (last axis) around f0.

    The FIR taps b are applied forward and backward - the result of
    ``scipy.signal.filtfilt(b, 1, x)`` on the signal zero-padded at both ends (|H|^2, no phase
    shift, no edge transients for signals that start and end at rest) - computed as one FFT
    convolution with b * b(-t) (b is symmetric), which is much faster for the long filters
    of narrow bands at high sampling rates.
    """
    b = bandpass_taps(fs, f0, bandwidth, numtaps, method)
    h2 = np.convolve(b, b[::-1])  # odd length 2n-1, centred: zero phase
    x = np.asarray(x, dtype=float)
    return _sig.fftconvolve(x, h2.reshape((1,) * (x.ndim - 1) + (-1,)), mode="same", axes=-1)


def envelope(x):
    """Envelope |analytic signal| (Hilbert transform) along the last axis."""
    return np.abs(_sig.hilbert(np.asarray(x, dtype=float), axis=-1))


def _parabolic_peak(t, y):
    i = int(np.argmax(y))
    if 0 < i < len(y) - 1:
        y0, y1, y2 = y[i - 1], y[i], y[i + 1]
        den = y0 - 2 * y1 + y2
        if den != 0:
            return t[i] + 0.5 * (y0 - y2) / den * (t[1] - t[0])
    return t[i]


def arrival_time_envelope(
    t,
    signal,
    f0,
    bandwidth=None,
    method: str = "centroid",
    numtaps=None,
    window=None,
    filter_method: str = "firwin",
    stft_window: float | None = None,
):
    """Arrival time of the envelope of a narrow-band wave at f0 (Appendix C procedure).

    The signal is band-passed around f0 with a zero-phase FIR (:func:`bandpass`), then
    the arrival is taken from its envelope:

    * ``"centroid"`` (default): energy centroid  int t e^2 dt / int e^2 dt  of the Hilbert
      envelope e.  Between two stations its delay is exactly the spectrum-weighted mean of
      the group slowness dk/domega times the distance: the robust group-delay estimate.
    * ``"peak"``: time of the envelope maximum (parabolic interpolation).
    * ``"stft"``: time of the maximum of |STFT(f0, t)| (Hann window of ``stft_window``
      seconds, default 4 / f0, hop 1 sample, evaluated at exactly f0 by one convolution) -
      the thesis's spectrogram-at-f0 method (Appendix C).

    t : uniformly sampled times [s]; window : optional (t_start, t_end) to restrict the
    search (e.g. to exclude a reflection).  Returns the time [s].
    """
    t = np.asarray(t, dtype=float)
    x = np.asarray(signal, dtype=float)
    dt = float(t[1] - t[0])
    fs = 1.0 / dt
    y = bandpass(x, fs, f0, bandwidth, numtaps, filter_method)
    sel = np.ones(len(t), dtype=bool) if window is None else (t >= window[0]) & (t <= window[1])
    if method == "stft":
        nw = int(round((4.0 / f0 if stft_window is None else stft_window) * fs)) | 1
        # STFT at the single frequency f0, hop 1 sample: |sum_m y[n+m] w[m] exp(-i w0 m dt)|,
        # i.e. the convolution of y with the Hann-windowed complex tone (centred window)
        m = np.arange(nw) - nw // 2
        kern = _sig.windows.hann(nw) * np.exp(-2j * np.pi * f0 * m * dt)
        mag = np.abs(_sig.fftconvolve(y, kern[::-1], mode="same"))
        return float(_parabolic_peak(t[sel], mag[sel]))
    e = np.abs(_sig.hilbert(y))
    if method == "peak":
        return float(_parabolic_peak(t[sel], e[sel]))
    if method == "centroid":
        w = e[sel] ** 2
        return float(np.sum(t[sel] * w) / np.sum(w))
    raise ValueError(f"method must be 'centroid', 'peak' or 'stft', got {method!r}")


def arrival_delay_xcorr(t, s1, s2):
    """Delay of s2 behind s1 [s] from the peak of their cross-correlation (parabolic
    interpolation): the arrival delay of a pulse that keeps its shape (non-dispersive wire)."""
    t = np.asarray(t, dtype=float)
    dt = float(t[1] - t[0])
    a = np.asarray(s1, dtype=float)
    b = np.asarray(s2, dtype=float)
    c = _sig.fftconvolve(b, a[::-1], mode="full")  # c[m] = sum_n b[n] a[n - (m - (N-1))]
    lags = (np.arange(len(c)) - (len(a) - 1)) * dt
    return float(_parabolic_peak(lags, c))


def envelope_delay(t, s1, s2, f0, **kw):
    """Envelope (group) delay of s2 behind s1 at f0: difference of :func:`arrival_time_envelope`."""
    return arrival_time_envelope(t, s2, f0, **kw) - arrival_time_envelope(t, s1, f0, **kw)


# ------------------------------------------------------------------------------------------------
# carrier (phase) delay
# ------------------------------------------------------------------------------------------------
def phase_at(t, x, f0):
    """Fourier coefficient sum x(t) exp(-i 2 pi f0 t) dt at exactly f0 (last axis)."""
    t = np.asarray(t, dtype=float)
    return np.asarray(x, dtype=float) @ np.exp(-2j * np.pi * f0 * t) * (t[1] - t[0])


def arrival_time_phase(t, s1, s2, f0, guess):
    """Carrier (phase) delay of s2 behind s1 at f0 [s].

    For a wave travelling from station 1 to station 2, S2(f0) = S1(f0) exp(-i k(f0) dx), so the
    cross-spectrum phase arg(S1 conj(S2)) = k dx = omega0 tau_phi (mod 2 pi).  The 2 pi
    ambiguity is resolved with ``guess`` (a delay known to within +- half a period 1/(2 f0)):
    the returned tau_phi is the solution closest to it.  The full records must be used (both
    stations see the whole burst, no reflections): then no band-pass is needed (the single
    Fourier coefficient is the narrowest filter).

    Caution: the envelope delay is a valid guess only if f0 |tau_phi - tau_g| < 1/2; in a
    dispersive wire with stations tens of metres apart it is not (100 Hz, 40 m: the carrier and
    envelope delays differ by 3.7 periods) - use :func:`phase_delays_chain` to unwrap.
    """
    w0 = 2 * np.pi * f0
    dphi = float(np.angle(phase_at(t, s1, f0) * np.conj(phase_at(t, s2, f0))))
    n = round((w0 * guess - dphi) / (2 * np.pi))
    return (dphi + 2 * np.pi * n) / w0


def phase_delays_chain(t, signals, f0):
    """Carrier delays at f0 of a chain of stations relative to the first one [s].

    ``signals`` (n_stations, n_t), stations ordered along the propagation direction and closer
    together than half a wavelength (phase steps < pi), so the phase is unwrapped in space -
    the zero-crossing tracking of the carrier along the wire.  Returns an array (n_stations,)
    starting at 0; the phase velocity is the slope of station distance against delay.
    """
    S = phase_at(t, np.atleast_2d(signals), f0)
    phi = -np.unwrap(np.angle(S))  # phase lag grows with distance: k x
    return (phi - phi[0]) / (2 * np.pi * f0)

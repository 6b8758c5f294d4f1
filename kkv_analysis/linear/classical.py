"""Classical margins: gain, phase and delay over every crossover, loop at a time, and one gain on every channel.

Definitions in :mod:`.margins`.
"""

from __future__ import annotations

import math
import warnings
from typing import Any

import control
import numpy as np
from scipy import optimize

from kkv_analysis.errors import ParameterError

from .hinf import hinf_norm
from .lti import (
    _NAN, DEFINED_STATUSES, _as_ss, _check_siso, _check_square, _closed_loop_matrix, _db, _derived, _dt, _growth,
    _max_real,
    _nyquist, _siso_resp, _static, frequency_grid, stability,
)
from .margin_results import ClassicalMargins, UniformGainMargin

#: A critical gain ``-1 / L(j w_p)`` beyond this factor (or below its inverse), i.e. beyond +-200 dB, is
#: round-off, not a margin (module docstring): the phase crossover is dropped.
CRITICAL_GAIN_LIMIT = 1e10
#: Former name of :data:`CRITICAL_GAIN_LIMIT` (the guard was first applied at ``w = 0`` only).
DC_INTEGRATOR_GAIN = CRITICAL_GAIN_LIMIT

#: ``|L| = 1`` and a critical gain of 1 are recognised to this relative tolerance.
_UNIT_RTOL = 1e-9

def _sign_change_roots(f, w: np.ndarray, vals: np.ndarray) -> list[float]:
    """Roots of ``f`` bracketed by sign changes of ``vals = f(w)``."""
    roots: list[float] = []
    finite = np.isfinite(vals)
    for k in range(len(w) - 1):
        a, b = vals[k], vals[k + 1]
        if not (finite[k] and finite[k + 1]):
            continue
        if a == 0.0:
            roots.append(float(w[k]))
        elif a * b < 0:
            try:
                roots.append(float(optimize.brentq(f, w[k], w[k + 1], xtol=1e-14, rtol=1e-13)))
            except ValueError:  # pragma: no cover - no bracket after all
                pass
    if len(vals) and finite[-1] and vals[-1] == 0.0:
        roots.append(float(w[-1]))
    return roots


def _wrap180(deg: float) -> float:
    """Wrap an angle to (-180, 180]."""
    x = math.fmod(deg + 180.0, 360.0)
    if x <= 0.0:
        x += 360.0
    return x - 180.0


def _python_control_crossovers(L: control.StateSpace) -> tuple[list[float], list[float]]:
    """Gain and phase crossovers from :func:`control.stability_margins`
    (``returnall=True``), or empty lists if it fails (it converts to a
    transfer function, which can be inaccurate for stiff loops).

    In continuous time only the two outputs used here are computed
    (:func:`_polynomial_crossovers`, python-control's 'poly' method line for
    line); python-control's third answer, the stability-margin frequencies,
    costs a polynomial root-finding of twice the degree and is not needed."""
    try:
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore")
            if _dt(L) == 0:
                wgc, wpc = _polynomial_crossovers(L)
            else:
                out = control.stability_margins(L, returnall=True)
                wgc, wpc = out[4], out[3]
        return [float(x) for x in np.atleast_1d(wgc)], [float(x) for x in np.atleast_1d(wpc)]
    except Exception:  # pragma: no cover - only a cross-check
        return [], []


def _polynomial_crossovers(L: control.StateSpace) -> tuple[np.ndarray, np.ndarray]:
    """``(wgc, wpc)`` of ``control.stability_margins(L, returnall=True)`` for a continuous-time SISO ``L``, the
    same numbers: python-control 0.10's 'poly' method (``margins._poly_iw``, ``_poly_iw_real_crossing``,
    ``_poly_iw_mag1_crossing`` with ``epsw = 0``, then its filter and sorts), written out here with the same
    numpy operations in the same order (tests/test_margins_speed.py checks the equality on the KKV loops)."""
    sys = control.ss2tf(L)
    num, den = sys.num[0][0], sys.den[0][0]
    num_iw = (1j) ** np.arange(len(num) - 1, -1, -1) * num  # G(s) at s = j w: real and imaginary parts in w
    den_iw = (1j) ** np.arange(len(den) - 1, -1, -1) * den
    # phase crossovers: Im H(j w) = 0, real w >= 0, where H(j w) <= 0
    test_w = np.polysub(np.polymul(num_iw.imag, den_iw.real), np.polymul(num_iw.real, den_iw.imag))
    w = np.roots(test_w)
    w = np.real(w[np.isreal(w)])
    w_180 = w[w >= 0.0]
    w180_resp = sys(1j * w_180, warn_infinite=False)
    # gain crossovers: |num(j w)|^2 - |den(j w)|^2 = 0, real w > 0
    w = np.roots(np.polysub(np.real(np.polymul(num_iw, num_iw.conj())), np.real(np.polymul(den_iw, den_iw.conj()))))
    w = np.real(w[np.isreal(w)])
    wc = w[w > 0.0]
    w_180 = w_180[w180_resp <= 0.0]
    return wc[np.argsort(wc)], w_180[np.argsort(w_180)]


def _resolvable(h: complex) -> bool:
    """Is ``|L|`` within ``1 / CRITICAL_GAIN_LIMIT .. CRITICAL_GAIN_LIMIT`` (a critical gain that is a margin)?"""
    return 1.0 / CRITICAL_GAIN_LIMIT < abs(h) < CRITICAL_GAIN_LIMIT


def _sensitivity(L: control.StateSpace) -> control.StateSpace:
    """``S = feedback(I, L) = (I + L)^-1`` (memoised by the content of ``L``: the same ``S`` for every skew)."""
    m = L.ninputs
    return _derived("sensitivity", lambda: control.feedback(_static(np.eye(m), L), L, sign=-1), L)


def classical_margins(L: Any, *, omega: Any = None) -> ClassicalMargins:
    """Gain, phase and delay margins of a SISO loop, all crossovers.

    Parameters
    ----------
    L : control.StateSpace or control.TransferFunction
        SISO loop transfer (negative feedback), continuous-time or
        discrete-time (``dt > 0``).
    omega : array_like, optional
        Search grid [rad/s]; default a dense log grid (100 points/decade,
        3 decades beyond the pole/zero frequencies, extra points at every
        pole/zero frequency, up to ``pi / dt`` in discrete time); a given
        grid is augmented with points next to every pole/zero frequency
        inside it (:func:`frequency_grid`). Crossovers are sign changes on
        the grid, refined by Brent's method; two crossovers closer than one
        grid step that cancel in sign are missed by the grid, but recovered
        if ``control.stability_margins(L, returnall=True)`` (polynomial
        roots) finds them: its crossovers are verified and merged in.

    Returns
    -------
    ClassicalMargins
        ``status="unstable"`` with NaN margins if the nominal closed loop is
        unstable; ``"marginal"`` loops get their margins with that status.
    """
    L = _as_ss(L)
    _check_siso(L)
    dt = _dt(L)
    nyq = _nyquist(L)
    status, poles, tol = stability(L)
    if status not in DEFINED_STATUSES:
        return ClassicalMargins(status=status, max_real_pole=_max_real(poles, dt), stability_tolerance=tol, dt=dt)

    w = frequency_grid(omega, L)
    w = w[w > 0]
    H = _siso_resp(L, w)

    # gain crossovers: log|L| = 0
    def logmag(x: float) -> float:
        return float(np.log(np.abs(_siso_resp(L, np.array([x]))[0])))

    with np.errstate(all="ignore"):
        lm = np.log(np.abs(H))
    wg = _sign_change_roots(logmag, w, lm)

    # phase crossovers: sin(angle L) = 0 with cos(angle L) < 0
    def sinphase(x: float) -> float:
        h = _siso_resp(L, np.array([x]))[0]
        return float(h.imag / abs(h))

    with np.errstate(all="ignore"):
        sp = H.imag / np.abs(H)
    wp_all = _sign_change_roots(sinphase, w, sp)

    # cross-check: python-control's polynomial crossovers (returnall=True);
    # any it finds that the grid missed are added once verified here.
    pc_wg, pc_wp = _python_control_crossovers(L)
    for x in pc_wg:
        if 0 < x <= nyq and not any(abs(x - y) <= 1e-6 * x for y in wg) and abs(logmag(x)) < 1e-6:
            wg.append(x)
    for x in pc_wp:
        if 0 < x < nyq and math.isfinite(x) and not any(abs(x - y) <= 1e-6 * x for y in wp_all):
            wp_all.append(x)
    wg.sort()
    wp_all.sort()
    wp: list[float] = []
    kc: list[float] = []
    for x in wp_all:
        h = _siso_resp(L, np.array([x]))[0]
        # a critical gain beyond +-200 dB is round-off (a split integrator, a moved DC zero): not a margin
        if np.isfinite(h) and h.real < 0 and abs(h.imag) <= 1e-6 * abs(h) and _resolvable(h):
            wp.append(x)
            kc.append(float(-1.0 / h.real))
    # w = 0 and w = inf (Nyquist in discrete time), when L is finite, real and negative there
    h0 = _siso_resp(L, np.array([0.0]))[0]
    if np.isfinite(h0) and _resolvable(h0) and abs(h0.imag) <= 1e-12 * max(1.0, abs(h0)) and h0.real < 0:
        wp.insert(0, 0.0)
        kc.insert(0, float(-1.0 / h0.real))
    if dt > 0:
        hn = _siso_resp(L, np.array([nyq]))[0]
        hinf = complex(hn.real, 0.0) if abs(hn.imag) <= 1e-9 * max(1.0, abs(hn)) else complex(_NAN)
        high_frequency_gain = _NAN
    else:
        hinf = complex(float(np.asarray(L.D)[0, 0]), 0.0)
        high_frequency_gain = abs(hinf)
    if np.isfinite(hinf) and hinf.real < 0 and _resolvable(hinf) and not (wp and wp[-1] == nyq):
        wp.append(nyq)
        kc.append(-1.0 / hinf.real)

    # a critical gain of 1 (to round-off) is a loop already on the boundary (a marginal one): 0 dB both ways
    up = [(k, x) for k, x in zip(kc, wp) if k > 1.0 - _UNIT_RTOL]
    low = [(k, x) for k, x in zip(kc, wp) if k < 1.0 + _UNIT_RTOL]
    k_up, w_up = min(up) if up else (math.inf, _NAN)
    k_low, w_low = max(low) if low else (0.0, _NAN)
    db_up = 20 * math.log10(k_up) if math.isfinite(k_up) else math.inf
    db_low = 20 * math.log10(k_low) if k_low > 0 else -math.inf
    if abs(db_low) < abs(db_up):
        gm, gm_db, gm_w = k_low, db_low, w_low
    else:
        gm, gm_db, gm_w = k_up, db_up, w_up

    # L(0) = -1 is a gain crossover at w = 0 with PM 0: a closed-loop pole at s = 0 (a marginal loop, e.g.
    # L = -1/(s+1)) that no delay moves -- delay margin 0. (|L(0)| = 1 with L(0) > 0, e.g. 1/(s+1), is not
    # counted, as python-control and ControlSystems.jl do not: its "PM" of 180 deg at w = 0 no delay reaches.)
    if np.isfinite(h0) and abs(h0 + 1.0) <= _UNIT_RTOL and not (wg and wg[0] == 0.0):
        wg.insert(0, 0.0)
    pms: list[float] = []
    taus: list[float] = []
    for x in wg:
        h = _siso_resp(L, np.array([x]))[0]
        pm = _wrap180(math.degrees(math.atan2(h.imag, h.real)) + 180.0)
        pms.append(pm)
        pm_plus = math.radians(pm % 360.0)
        if x > 0.0:
            taus.append(pm_plus / x)
        else:
            taus.append(0.0 if abs(pm) <= 1e-9 else math.inf)
    if wg:
        i = int(np.argmin(np.abs(pms)))
        pm, pm_w = pms[i], wg[i]
        j = int(np.argmin(taus))
        tau, tau_w = taus[j], wg[j]
    else:
        pm, pm_w, tau, tau_w = math.inf, _NAN, math.inf, _NAN
    note = ""
    if dt == 0 and high_frequency_gain >= 1.0:
        # neutral-type delayed loop: roots near Re s = ln|D| / tau for every tau > 0 (module docstring)
        tau, tau_w = 0.0, math.inf
        note = (f"|L(j inf)| = {high_frequency_gain:.6g} >= 1: with any delay tau > 0 the loop has closed-loop "
                f"roots near Re s = ln|L(j inf)| / tau {'> 0' if high_frequency_gain > 1 else '= 0'}; "
                "delay margin 0")
    elif dt > 0 and wg:
        note = f"discrete time: {tau / dt:.6g} sampling periods of {dt:g} s"

    # min_w |1 + L| = 1 / ||S||_inf, as a norm
    s_norm, s_w = hinf_norm(_sensitivity(L))
    return ClassicalMargins(
        status=status,
        max_real_pole=_max_real(poles, dt),
        stability_tolerance=tol,
        delay_margin_samples=tau / dt if dt > 0 else _NAN,
        stability_margin=1.0 / s_norm if s_norm > 0 else math.inf,
        stability_margin_frequency=s_w if math.isfinite(s_norm) else _NAN,
        gain_margin=gm,
        gain_margin_db=gm_db,
        gain_margin_frequency=gm_w,
        gain_margin_upper=k_up,
        gain_margin_upper_frequency=w_up,
        gain_margin_lower=k_low,
        gain_margin_lower_frequency=w_low,
        phase_margin_deg=pm,
        phase_margin_frequency=pm_w,
        delay_margin_s=tau,
        delay_margin_frequency=tau_w,
        delay_margin_note=note,
        high_frequency_gain=high_frequency_gain,
        dt=dt,
        gain_crossovers=tuple(wg),
        phase_margins_deg=tuple(pms),
        phase_crossovers=tuple(wp),
        critical_gains=tuple(kc),
    )


# --------------------------------------------------------------------------
# loop at a time
# --------------------------------------------------------------------------
def loop_at_a_time(L: Any, channel: int) -> control.StateSpace:
    """SISO loop of one channel with every other loop closed.

    With ``L`` partitioned into channel ``i`` and the rest ``r``, break the
    loop at channel ``i`` only: ``u_r = -y_r`` gives
    ``y_r = (I + L_rr)^-1 L_ri u_i`` and ``y_i = L_ii u_i + L_ir u_r``, so

        ``L_i,eff = L_ii - L_ir (I + L_rr)^-1 L_ri``.

    It is computed as element (i, i) of ``feedback(L, K)`` with
    ``K = I`` except ``K_ii = 0`` (``feedback(L, K) = L (I + K L)^-1``). No
    ``minreal``: the realisation keeps every state of ``L``, so closing the
    remaining loop gives exactly the poles of ``feedback(L, I)`` and the
    nominal-stability check of the effective loop is that of the full loop.

    Parameters
    ----------
    L : control.StateSpace
        Square m x m loop transfer.
    channel : int
        0-based channel index.

    Returns
    -------
    control.StateSpace
        The 1 x 1 effective loop transfer.
    """
    L = _as_ss(L)
    m = _check_square(L)
    if not (isinstance(channel, (int, np.integer)) and 0 <= channel < m):
        raise ParameterError(f"channel: must be an int in [0, {m - 1}], got {channel!r}")
    if m == 1:
        return L
    def build() -> control.StateSpace:
        K = np.eye(m)
        K[channel, channel] = 0.0
        cl = control.feedback(L, _static(K, L), sign=-1)
        return cl[channel, channel]

    return _derived("loop_at_a_time", build, L, extra=int(channel))


def loop_at_a_time_margins(L: Any, *, omega: Any = None) -> list[ClassicalMargins]:
    """Classical margins of every channel, the others closed.

    Parameters
    ----------
    L : control.StateSpace
        Square loop transfer.
    omega : array_like, optional
        Passed to :func:`classical_margins`.

    Returns
    -------
    list of ClassicalMargins
        One per channel, in channel order.
    """
    L = _as_ss(L)
    m = _check_square(L)
    return [classical_margins(loop_at_a_time(L, i), omega=omega) for i in range(m)]


def _max_real_scaled(L: control.StateSpace, k: float) -> float:
    """Largest growth (``Re p``, or ``|p| - 1`` in discrete time) of the poles of ``feedback(k L, I)``
    (inf when ``I + k D`` is singular)."""
    Acl = _closed_loop_matrix(L, k)
    if Acl is None:
        return math.inf
    return float(np.max(_growth(np.linalg.eigvals(Acl), _dt(L)))) if Acl.size else -math.inf


def uniform_gain_margin(L: Any, *, k_max: float = 1e4, points_per_decade: int = 20) -> UniformGainMargin:
    """The range of one gain ``k`` applied to **every** channel at once (``k L``) that keeps the loop stable.

    Loop-at-a-time margins scale one channel; this scales all of them
    together: the question "the plant's actuator slope is ``k`` times the
    model's on every axis". The closed loop ``feedback(k L, I)`` is tested
    directly: its poles are those of ``A - k B (I + k D)^-1 C``. ``k`` is
    scanned on a log grid from 1 up to ``k_max`` and down to ``1/k_max``
    (``points_per_decade``); the first unstable grid value each way is
    bisected to 1e-9 relative. A stability island beyond the first
    unstable value is not reported (the range containing ``k = 1`` is).

    Returns
    -------
    UniformGainMargin
        ``k_lower``, ``k_upper`` (0 and inf when none is found within
        ``1/k_max .. k_max``, with ``searched_to``), and both in dB; NaN
        numbers when the nominal loop is not stable.
    """
    L = _as_ss(L)
    _check_square(L)
    if not (isinstance(k_max, (int, float)) and not isinstance(k_max, bool) and math.isfinite(k_max) and k_max > 1):
        raise ParameterError(f"k_max: must be a finite number > 1; got {k_max!r}")
    if not (isinstance(points_per_decade, (int, np.integer)) and 1 <= points_per_decade <= 10_000):
        raise ParameterError(f"points_per_decade: must be an int in [1, 10000]; got {points_per_decade!r}")
    status, _, _ = stability(L)
    if status != "stable":
        # a marginal loop has no stable range around k = 1 to measure: some pole already sits on the boundary
        return UniformGainMargin(status=status, searched_to=float(k_max))

    # the nominal loop has passed the strict test (every pole left of -tol); the boundary in k is where a
    # pole reaches Re = 0 exactly, so that k_upper of a SISO loop equals its classical gain margin
    def unstable(k: float) -> bool:
        return _max_real_scaled(L, k) >= 0.0

    n = int(math.ceil(math.log10(k_max) * points_per_decade))
    found = {}
    for side, ks in (("upper", np.logspace(0, math.log10(k_max), n + 1)[1:]),
                     ("lower", np.logspace(0, -math.log10(k_max), n + 1)[1:])):
        prev, edge = 1.0, None
        for k in ks:
            if unstable(float(k)):
                edge = (prev, float(k))
                break
            prev = float(k)
        if edge is None:
            found[side] = math.inf if side == "upper" else 0.0
            continue
        a, b = edge  # a stable, b unstable
        while abs(b - a) > 1e-9 * max(a, b):
            mid = math.sqrt(a * b)
            if unstable(mid):
                b = mid
            else:
                a = mid
        found[side] = 0.5 * (a + b)
    return UniformGainMargin(status="stable", k_lower=found["lower"], k_upper=found["upper"],
                             k_lower_db=_db(found["lower"]), k_upper_db=_db(found["upper"]),
                             searched_to=float(k_max))


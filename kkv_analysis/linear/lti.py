"""The loop as an LTI object: its time base, frequency response, search grids and closed-loop stability.

The groundwork of :mod:`.margins` (whose docstring gives the conventions):
checks of a loop transfer (square, SISO, continuous or discrete with
``dt > 0``), its frequency response at ``j w`` or ``exp(j w dt)``, the
frequency grids that resolve every lightly damped root, and
:func:`stability` -- stable, marginal or unstable, with the tolerance.
"""

from __future__ import annotations

import math
import warnings
from typing import Any

import control
import numpy as np

from kkv_analysis.errors import ParameterError

try:  # slycot is a declared dependency (TB05AD, Laub's frequency response); python-control's horner otherwise
    from slycot import tb05ad as _tb05ad
except ImportError:  # pragma: no cover
    _tb05ad = None
try:  # the Fortran wrapper slycot's tb05ad(job="NH") calls (its own check of info skipped when info == 0)
    from slycot._wrapper import tb05ad_nh as _tb05ad_nh
except ImportError:  # pragma: no cover
    _tb05ad_nh = None

#: Relative tolerance of the stability test. With ``tol = STABILITY_RTOL * max(1, ||A_cl||_2)``, a
#: continuous-time closed loop is *stable* when every pole has ``Re(p) < -tol``, *unstable* when some pole
#: has ``Re(p) > tol`` and *marginal* otherwise (a pole within ``tol`` of the imaginary axis: an integrator
#: left in the closed loop, an undamped oscillator, or a pole too close to the axis for double precision
#: to say on which side it lies). A discrete-time loop uses ``|p| < 1 - tol`` / ``|p| > 1 + tol``.
STABILITY_RTOL = 1e-9

#: The three answers of :func:`stability`.
STABILITY_STATUSES = ("stable", "marginal", "unstable")

#: Statuses whose margins are computed: a marginal loop still has well-defined crossovers and disk
#: margins (``alpha`` is 0 when the pole near the axis is seen by the loop), so they are reported, with
#: the status beside them.
DEFINED_STATUSES = ("stable", "marginal")

_GRID_POINTS_PER_DECADE = 100
_SKEW_MAX_NOTE = "sigma is the skew of Seiler et al. (2020)"
_NAN = math.nan


def _as_ss(L: Any, name: str = "L") -> control.StateSpace:
    if isinstance(L, control.TransferFunction):
        L = control.ss(L)
    if not isinstance(L, control.StateSpace):
        raise ParameterError(
            f"{name}: expected a control.StateSpace (or TransferFunction), got "
            f"{type(L).__name__}"
        )
    dt = L.dt
    if dt is True:
        raise ParameterError(
            f"{name}: a discrete-time loop needs its sampling period; got dt=True (unspecified): "
            "build it with dt=<seconds> (> 0)"
        )
    if dt not in (None, 0) and not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0):
        raise ParameterError(f"{name}: dt must be 0 (continuous time) or a finite period > 0 [s]; got {dt!r}")
    return L


def _dt(L: control.StateSpace) -> float:
    """Sampling period [s]; 0 for continuous time (``dt`` None or 0)."""
    return float(L.dt) if L.dt not in (None, 0) else 0.0


def _nyquist(L: control.StateSpace) -> float:
    """The highest frequency of the loop [rad/s]: ``pi / dt``, or ``inf`` in continuous time."""
    dt = _dt(L)
    return math.pi / dt if dt > 0 else math.inf


def _static(D: np.ndarray, like: control.StateSpace) -> control.StateSpace:
    """A static gain on the time base of ``like`` (python-control refuses to connect dt = 0 with dt > 0)."""
    return control.ss([], [], [], D, dt=like.dt if _dt(like) > 0 else 0)


def _check_square(L: control.StateSpace, name: str = "L") -> int:
    if L.ninputs != L.noutputs:
        raise ParameterError(
            f"{name}: loop transfer must be square, got {L.noutputs}x{L.ninputs}"
        )
    return L.ninputs


def _check_siso(L: control.StateSpace, name: str = "L") -> None:
    if L.ninputs != 1 or L.noutputs != 1:
        raise ParameterError(
            f"{name}: expected a SISO loop, got {L.noutputs}x{L.ninputs}; use "
            "loop_at_a_time(L, channel) first"
        )


def _check_sigma(sigma: float) -> float:
    try:
        sigma = float(sigma)
    except (TypeError, ValueError):
        raise ParameterError(f"sigma: must be a real number ({_SKEW_MAX_NOTE}); got {sigma!r}") from None
    if not math.isfinite(sigma):
        raise ParameterError(f"sigma: must be finite, got {sigma} ({_SKEW_MAX_NOTE})")
    return sigma


#: Bounded memos of :func:`_freqresp`, :func:`stability` and :func:`_characteristic_frequencies`, keyed by the
#: *content* of a realisation (its matrices' bytes and ``dt``): one operating point builds the same systems
#: again and again (``S = feedback(I, L)`` for every skew, each channel's loop-at-a-time loop for the
#: classical and every disk margin), and python-control returns a new object each time. A hit returns what
#: the computation would return, bit for bit (the same LAPACK calls on the same numbers); a miss computes
#: it. Arrays handed out from a memo are read-only.
_MEMO_SIZE = 96
#: Grid responses are the large entries (one operating point makes about 25 of them): fewer are kept.
_RESPONSE_MEMO_SIZE = 40
_HESSENBERG: dict = {}
_RESPONSES: dict = {}
#: Systems derived from a realisation by python-control's block algebra (``S = feedback(I, L)``, each channel's
#: loop-at-a-time loop, ...), memoised by the content of the realisation they come from (:func:`_derived`).
_DERIVED: dict = {}
_STABILITY: dict = {}
_ROOTS: dict = {}


def _sys_key(sys: control.StateSpace) -> tuple:
    """The memo key of a realisation: its matrices' bytes and ``dt``. Kept on the object with the ids of the
    arrays it was made from, so the bytes are read once per object (a matrix *replaced* on the object is
    seen; python-control's systems are not modified in place by this package)."""
    ids = (id(sys.A), id(sys.B), id(sys.C), id(sys.D), sys.dt)
    cached = getattr(sys, "_kkv_memo_key", None)
    if cached is not None and cached[0] == ids:
        return cached[1]
    A, B, C, D = (np.asarray(getattr(sys, k)) for k in "ABCD")
    key = (A.shape, B.shape, C.shape, D.shape, A.dtype.str, A.tobytes(), B.tobytes(), C.tobytes(), D.tobytes(),
           _dt(sys))
    try:
        sys._kkv_memo_key = (ids, key)
    except AttributeError:  # pragma: no cover - a system class with slots
        pass
    return key


def _remember(memo: dict, key, value, size: int = _MEMO_SIZE):
    if len(memo) >= size:
        memo.pop(next(iter(memo)))  # the oldest entry (dicts keep insertion order)
    memo[key] = value
    return value


def _derived(tag: str, build, *systems: control.StateSpace, extra=()) -> control.StateSpace:
    """``build()`` -- a system made from ``systems`` by python-control's interconnection algebra (``feedback``,
    products) -- memoised by the content of ``systems`` (:func:`_sys_key`), ``tag`` and ``extra``: the same
    operations on the same numbers give the same realisation, so a hit is what ``build()`` would return, matrix
    for matrix (the object is shared; this package never modifies a system in place)."""
    key = (tag, extra, *(_sys_key(s) for s in systems))
    hit = _DERIVED.get(key)
    if hit is None:
        hit = _remember(_DERIVED, key, build())
    return hit


def _frozen(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a


def _laub(sys: control.StateSpace, key: tuple, x: np.ndarray) -> np.ndarray:
    """``C (x I - A)^-1 B + D`` at every ``x`` (shape (p, m, N)), as ``StateSpace.horner`` computes it with
    slycot's TB05AD (Laub's method), but with the Hessenberg form of ``A`` computed once per realisation:
    python-control reduces ``A`` anew in every call (job ``'NG'`` at its first frequency), which dominates a
    call at one frequency. TB05AD's ``'NH'`` evaluation from the stored form gives the same numbers, bit for
    bit (its ``'NG'`` call reduces, then evaluates with the same code). Anything unusual -- no slycot, at
    most one state, TB05AD raising at a pole -- goes to ``horner`` itself, which then does what it does."""
    n, m, p = sys.nstates, sys.ninputs, sys.noutputs
    if n <= 1 or x.size == 0 or _tb05ad is None:
        return _horner(sys, x)
    D = np.asarray(sys.D)
    out = np.empty((p, m, x.size), dtype=complex)
    try:
        hess = _HESSENBERG.get(key)
        start = 0
        if hess is None:
            at, bt, ct, g0, _, _ = _tb05ad(n, m, p, x[0], sys.A, sys.B, sys.C, job="NG")
            hess = _remember(_HESSENBERG, key, (at, bt, ct))
            out[:, :, 0] = g0 + D
            start = 1
        at, bt, ct = hess
        for k in range(start, x.size):
            # slycot's tb05ad(..., job="NH") is this call of its Fortran wrapper plus the check of info; on
            # info != 0 the public function runs again and raises or warns as it does
            g, _, info = _tb05ad_nh(n, m, p, x[k], at, bt, ct) if _tb05ad_nh is not None else (None, None, -1)
            if info != 0:
                g = _tb05ad(n, m, p, x[k], at, bt, ct, job="NH")[0]
            out[:, :, k] = g + D
    except Exception:  # as horner: its own fallback (numpy solve, inf/nan at a pole) for the whole array
        return _horner(sys, x)
    return out


def _horner(sys: control.StateSpace, x: np.ndarray) -> np.ndarray:
    with warnings.catch_warnings():
        # a pole on the imaginary axis (an integrator at w = 0) gives inf/nan,
        # which the callers handle explicitly
        warnings.filterwarnings("ignore", message="singular matrix in frequency response")
        return np.asarray(sys.horner(x))


def _freqresp(sys: control.StateSpace, w: np.ndarray) -> np.ndarray:
    """Frequency response at ``j w`` (continuous) or ``exp(j w dt)`` (discrete), shape (N, p, m).

    Responses on a grid (more than one frequency) are memoised by the realisation's content (read-only
    result); every call reuses the realisation's Hessenberg form (:func:`_laub`)."""
    w = np.atleast_1d(np.asarray(w, dtype=float))
    dt = _dt(sys)
    x = np.exp(1j * w * dt) if dt > 0 else 1j * w
    x = np.atleast_1d(x).astype(complex, copy=False)
    key = _sys_key(sys)
    rkey = (key, x.tobytes()) if x.size > 1 else None
    if rkey is not None and rkey in _RESPONSES:
        return _RESPONSES[rkey]
    with np.errstate(all="ignore"):
        H = _laub(sys, key, x)
    H = H.transpose(2, 0, 1)  # (p, m, N) -> (N, p, m), the view np.moveaxis(H, -1, 0) gives
    if rkey is not None:
        _remember(_RESPONSES, rkey, _frozen(H), _RESPONSE_MEMO_SIZE)
    return H


def _siso_resp(L: control.StateSpace, w: np.ndarray) -> np.ndarray:
    return _freqresp(L, w)[:, 0, 0]


def _system_roots(sys: control.StateSpace) -> list:
    """Poles (eigenvalues of ``A``) and, for a SISO system, zeros, mapped to ``s`` in discrete time;
    memoised by content (the same list for the same realisation)."""
    key = _sys_key(sys)
    hit = _ROOTS.get(key)
    if hit is not None:
        return hit
    lam = list(np.linalg.eigvals(sys.A)) if sys.nstates else []
    if sys.ninputs == 1 and sys.noutputs == 1 and sys.nstates:
        try:
            lam += list(control.zeros(sys))
        except Exception:  # pragma: no cover - zeros are only a grid hint
            pass
    dt = _dt(sys)
    if dt > 0:
        lam = [np.log(complex(z)) / dt for z in lam if np.isfinite(z) and abs(z) > 1e-300]
    return _remember(_ROOTS, key, tuple(lam))


def _characteristic_frequencies(*systems: control.StateSpace, damping: bool = False):
    """Pole (and SISO zero) frequencies ``|z|`` and ``|Im z|``; with ``damping=True`` also the
    damping ratio ``-Re z / |z|`` of the root each frequency comes from (as a second array).
    A discrete root ``z`` is mapped to ``s = log(z) / dt`` first (z = 0 has no frequency)."""
    freqs: list[float] = []
    zetas: list[float] = []
    for sys in systems:
        for z in _system_roots(sys):
            zeta = abs(z.real) / abs(z) if abs(z) > 0 else 1.0
            for f in (abs(z), abs(z.imag)):
                if np.isfinite(f) and f > 1e-12:
                    freqs.append(float(f))
                    zetas.append(float(zeta))
    if damping:
        return np.asarray(freqs), np.asarray(zetas)
    return np.asarray(freqs)


def _default_grid(*systems: control.StateSpace, points_per_decade: int = _GRID_POINTS_PER_DECADE) -> np.ndarray:
    """Dense log grid covering every pole/zero frequency by 3 decades (up to the Nyquist frequency
    of a discrete loop, which is included).

    Each pole/zero magnitude and imaginary part is added to the grid with
    close neighbours, so lightly damped resonances are not stepped over.
    """
    f = _characteristic_frequencies(*systems)
    nyq = min((_nyquist(s) for s in systems), default=math.inf)
    if f.size:
        lo = math.floor(math.log10(f.min())) - 3
        hi = math.ceil(math.log10(f.max())) + 3
    else:
        lo, hi = -3, 3
    if math.isfinite(nyq):
        hi = min(hi, math.log10(nyq))
        lo = min(lo, hi - 3)
    n = int((hi - lo) * points_per_decade) + 1
    w = _with_resonances(np.logspace(lo, hi, n), f)
    if math.isfinite(nyq):
        w = np.unique(np.append(w[w < nyq], nyq))
    return w


_RESONANCE_NEIGHBOURS = np.array([0.9, 0.97, 0.99, 0.997, 1.0, 1.003, 1.01, 1.03, 1.1])


def _with_resonances(w: np.ndarray, f: np.ndarray) -> np.ndarray:
    """``w`` plus close neighbours of every characteristic frequency in ``f``."""
    if not f.size:
        return np.unique(w)
    return np.unique(np.concatenate([w, (f[:, None] * _RESONANCE_NEIGHBOURS[None, :]).ravel()]))


def frequency_grid(omega: Any, *systems: control.StateSpace) -> np.ndarray:
    """The search grid: the default one, or the caller's ``omega`` augmented with the resonances of ``systems``.

    A caller's grid is augmented with close neighbours of every pole/zero
    frequency inside it whose feature is narrower than the grid's spacing: a
    root with damping ratio ``zeta`` shapes the response over a relative
    width of about ``2 zeta``, so a root with ``2 zeta`` above the grid's
    largest relative step is resolved by the grid itself and gets no extra
    points. A lightly damped pole pair has a resonance narrower than the
    spacing of any practical log grid (the KKV loop's observer pair, -0.05
    +- 10j, zeta = 0.005, peaks over about 0.1 rad/s where a 61-point grid
    over six decades steps by 26 %), and a crossover or a disk-margin peak
    stepped over is a margin silently missed.

    For a discrete loop a caller's grid must stay at or below the Nyquist
    frequency ``pi / dt`` (above it the response aliases); ``pi / dt`` is
    added.
    """
    nyq = min((_nyquist(s) for s in systems), default=math.inf)
    if omega is None:
        return _default_grid(*systems)
    w = _check_grid(omega)
    if math.isfinite(nyq):
        if w.max() > nyq * (1 + 1e-12):
            raise ParameterError(
                f"omega: a discrete-time loop (dt = {math.pi / nyq:g} s) is defined up to its Nyquist frequency "
                f"pi/dt = {nyq:.6g} rad/s; got frequencies up to {w.max():.6g} rad/s"
            )
        w = np.unique(np.append(w[w < nyq], nyq))
    f, zeta = _characteristic_frequencies(*systems, damping=True)
    wp = w[w > 0]
    step = float(np.max(wp[1:] / wp[:-1]) - 1.0) if wp.size > 1 else math.inf
    keep = (2.0 * zeta < step) & (f >= w.min()) & (f <= w.max())
    return _with_resonances(w, f[keep])


def _check_grid(omega: Any, min_points: int = 3) -> np.ndarray:
    try:
        w = np.unique(np.asarray(omega, dtype=float).ravel())
    except (TypeError, ValueError):
        raise ParameterError(f"omega: must be an array of frequencies [rad/s]; got {omega!r}") from None
    if w.size < min_points or not np.all(np.isfinite(w)) or np.any(w < 0):
        raise ParameterError(
            f"omega: need at least {min_points} finite, non-negative frequencies [rad/s]; got "
            f"{w.size} values in [{w.min() if w.size else _NAN:g}, {w.max() if w.size else _NAN:g}]"
        )
    return w


def _closed_loop_matrix(L: control.StateSpace, k: float = 1.0) -> np.ndarray | None:
    """``A_cl`` of ``feedback(k L, I)``: with ``u = r - y``, ``(I + k D) u = r - k C x``, so
    ``A_cl = A - k B (I + k D)^-1 C`` (the same in discrete time); None when ``I + k D`` is singular
    (the loop is not well posed)."""
    IpD = np.eye(L.ninputs) + k * np.asarray(L.D, dtype=float)
    if np.linalg.cond(IpD) > 1e12:
        return None
    if not L.nstates:
        return np.zeros((0, 0))
    return L.A - k * L.B @ np.linalg.solve(IpD, L.C)


def closed_loop_poles(L: Any) -> np.ndarray:
    """Poles of ``feedback(L, I)`` from the state-space realisation of ``L``.

    With ``x' = A x + B u``, ``y = C x + D u`` and ``u = r - y``,
    ``(I + D) u = r - C x``, so ``A_cl = A - B (I + D)^-1 C``.

    Raises
    ------
    ParameterError
        If ``I + D`` is singular (the loop is not well posed).
    """
    L = _as_ss(L)
    _check_square(L)
    Acl = _closed_loop_matrix(L)
    if Acl is None:
        raise ParameterError("L: I + D is singular, the feedback loop is not well posed")
    return np.linalg.eigvals(Acl) if Acl.size else np.zeros(0, dtype=complex)


def _growth(poles: np.ndarray, dt: float) -> np.ndarray:
    """Distance past the stability boundary: ``Re p`` (continuous) or ``|p| - 1`` (discrete)."""
    return np.abs(poles) - 1.0 if dt > 0 else poles.real


def stability(L: Any) -> tuple[str, np.ndarray, float]:
    """Nominal stability of ``feedback(L, I)``: stable, marginal or unstable.

    Parameters
    ----------
    L : control.StateSpace
        Square loop transfer (negative feedback), continuous or discrete.

    Returns
    -------
    status : str
        ``"stable"`` when every closed-loop pole has ``Re(p) < -tol``
        (discrete: ``|p| < 1 - tol``); ``"unstable"`` when some pole has
        ``Re(p) > tol`` (``|p| > 1 + tol``) or ``I + D`` is singular (the
        loop is not well posed); ``"marginal"`` otherwise. ``tol =
        STABILITY_RTOL * max(1, ||A_cl||_2)``. Poles of the *realisation*
        are used, so hidden (uncontrollable or unobservable) modes of ``L``
        count -- that is internal stability of the interconnection ``L`` was
        built from.
    poles : ndarray of complex
        The closed-loop poles (empty for a static loop or an ill-posed one).
    tol : float
        The tolerance used (NaN for an ill-posed loop).
    """
    L = _as_ss(L)
    _check_square(L)
    key = _sys_key(L)
    hit = _STABILITY.get(key)
    if hit is None:
        hit = _remember(_STABILITY, key, _stability(L))
    status, poles, tol = hit
    return status, poles.copy(), tol


def _stability(L: control.StateSpace) -> tuple[str, np.ndarray, float]:
    Acl = _closed_loop_matrix(L)
    if Acl is None:
        return "unstable", np.zeros(0, dtype=complex), _NAN
    if not Acl.size:
        return "stable", np.zeros(0, dtype=complex), 0.0
    poles = np.linalg.eigvals(Acl)
    tol = STABILITY_RTOL * max(1.0, float(np.linalg.norm(Acl, 2)))
    g = _growth(poles, _dt(L))
    if np.all(g < -tol):
        return "stable", poles, tol
    if np.any(g > tol):
        return "unstable", poles, tol
    return "marginal", poles, tol


def nominally_stable(L: Any) -> tuple[bool, np.ndarray]:
    """Is the nominal closed loop ``feedback(L, I)`` stable (:func:`stability` says ``"stable"``)?

    Returns
    -------
    stable : bool
    poles : ndarray of complex
        The closed-loop poles (empty for a static loop or an ill-posed one).
    """
    status, poles, _ = stability(L)
    return status == "stable", poles


def _max_real(poles: np.ndarray, dt: float = 0.0) -> float:
    return float(np.max(_growth(poles, dt))) if poles.size else -math.inf



def _db(x: float) -> float:
    if x <= 0.0:
        return -math.inf
    if math.isinf(x):
        return math.inf
    return 20.0 * math.log10(x)

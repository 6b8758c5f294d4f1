"""Stability margins of LTI loop transfers: classical, delay, disk, multi-loop.

Conventions
-----------
A *loop transfer* ``L`` is a continuous-time, square (m x m)
:class:`control.StateSpace` in **negative** feedback with the identity, i.e.
the closed loop is ``feedback(L, I)``; ``S = (I + L)^-1`` and
``T = L (I + L)^-1 = I - S``. Breaking the loop at the plant input gives
``L_i = K P``, at the plant output ``L_o = P K``.

Every margin is computed only after the nominal closed loop has been found
stable (:func:`nominally_stable`). The margins of an unstable loop are
reported as ``status="unstable"`` with every margin ``None`` -- never as
numbers, since margins measure the distance to instability of a stable loop.

Definitions (and where they come from)
--------------------------------------
Classical margins (:func:`classical_margins`), SISO ``L``:

* gain crossovers ``w_g``: ``|L(j w_g)| = 1``; phase crossovers ``w_p``:
  ``L(j w_p)`` real and negative (including ``w = 0`` and ``w = inf`` when
  ``L`` is finite, real and negative there). At a phase crossover the
  critical gain ``k = -1 / L(j w_p)`` makes ``1 + k L`` vanish on the
  imaginary axis; the stable gain range containing 1 is
  ``(k_lower, k_upper)`` with ``k_upper`` the smallest critical gain above 1
  (``inf`` if none) and ``k_lower`` the largest below 1 (``0`` if none). The
  reported gain margin is the one nearer to 0 dB.
* phase margin at crossover k: ``PM_k = angle(L(j w_k)) + 180 deg``, wrapped
  to (-180, 180]; the phase margin is the ``PM_k`` of least magnitude.
* delay margin: a delay ``tau`` multiplies ``L`` by ``exp(-j w tau)``; the
  loop first touches -1 when ``w_k tau = PM_k^+`` at some crossover, with
  ``PM_k^+ = PM_k mod 360 deg`` in [0, 360). Hence
  ``DM = min_k PM_k^+ [rad] / w_k [rad/s]`` (seconds), over **all** gain
  crossovers. (:func:`control.stability_margins` by default reports one
  crossover only; here the crossovers are found on a dense log grid,
  refined by :func:`scipy.optimize.brentq`, and those of
  ``stability_margins(L, returnall=True)`` are merged in once verified.)

Disk margins (:func:`disk_margin`), Seiler, Packard & Gahinet, "An
introduction to disk margins", IEEE Control Systems Magazine 40(5), 2020:

* the loop gain is multiplied by ``f`` in the disk
  ``D(alpha, sigma) = {(1 + (1 - sigma)/2 delta) / (1 - (1 + sigma)/2 delta) :
  |delta| < alpha}``; ``sigma = 0`` balanced, ``sigma = +1`` S-based,
  ``sigma = -1`` T-based;
* SISO: ``alpha_max = 1 / || S + (sigma - 1)/2 ||_inf``;
* multi-loop (an independent ``f_i`` in every channel at once):
  ``alpha_max = 1 / sup_w mu_Delta(S(jw) + (sigma - 1)/2 I)`` with ``Delta``
  diagonal complex. ``mu`` is bounded above (:mod:`.mu`: SLICOT AB13MD, what
  :func:`control.disk_margins` uses, for up to three channels; D-scaling by
  BFGS above), so ``alpha`` is a **lower bound** (exact for up to three
  scalar blocks, where the D-scaling bound is tight);
  a lower bound on ``mu`` (``max_Q rho(Q M)`` over unitary diagonal ``Q``)
  at the worst frequency gives an upper bound on ``alpha``;
* disk to margins: the real-axis intercepts (``delta = -alpha, +alpha``)
  ``gmin = (1 - (1 - sigma) alpha/2) / (1 + (1 + sigma) alpha/2)`` and
  ``gmax = (1 + (1 - sigma) alpha/2) / (1 - (1 + sigma) alpha/2)``
  (``gmax = inf`` once ``(1 + sigma) alpha / 2 >= 1``: the disk becomes a
  half plane or the outside of a circle, both unbounded along the positive
  real axis; a lower intercept ``<= 0`` means the gain may drop to zero,
  ``-inf`` dB); the unit circle meets the disk boundary where
  ``cos(PM) = (1 + gmin gmax) / (gmin + gmax)`` (``= gmin`` when
  ``gmax = inf``), so the disk phase margin is ``arccos`` of that, or 180
  deg when the whole unit circle lies in the disk.
* simultaneous input-and-output perturbations (:func:`simultaneous_disk_margin`):
  ``f`` factors at every plant input and every plant output at once; the
  matrix seen by ``diag(delta)`` is derived in that function's docstring.

The worst-case frequency is refined beyond the grid by bounded scalar
minimisation (:func:`scipy.optimize.minimize_scalar`, in ``log10 w``) between
the grid neighbours of the few smallest grid values.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from dataclasses import dataclass
from typing import Any, Literal

import control
import numpy as np
from scipy import optimize

from kkv_analysis.errors import ParameterError
from kkv_analysis.report.jsonio import to_jsonable

from .mu import AB13MD_AVAILABLE
from .mu import mu_lower as _mu_lower
from .mu import mu_upper as _mu_upper
from .mu import mu_upper_grid as _mu_upper_grid
from .mu import osborne_log_scaling, scaled_sigma

__all__ = [
    "ClassicalMargins",
    "DiskMargin",
    "SigmaData",
    "LoopResponse",
    "nominally_stable",
    "closed_loop_poles",
    "classical_margins",
    "loop_at_a_time",
    "loop_at_a_time_margins",
    "disk_margin",
    "disk_gain_phase",
    "simultaneous_disk_margin",
    "sigma_plot_data",
    "loop_response",
    "frequency_grid",
    "uniform_gain_margin",
    "STABILITY_RTOL",
]

#: Relative tolerance of the stability test: the closed loop is stable iff
#: every pole has ``Re(p) < -STABILITY_RTOL * max(1, ||A_cl||_2)``. A pole
#: closer than that to the imaginary axis (an integrator left in the closed
#: loop, a marginal oscillator) counts as *not* stable.
STABILITY_RTOL = 1e-9

_GRID_POINTS_PER_DECADE = 100

#: A loop whose DC gain exceeds this (or is below its inverse) is treated as having an integrator (a zero)
#: at s = 0: w = 0 is then not a phase crossover.
DC_INTEGRATOR_GAIN = 1e10
_SKEW_MAX_NOTE = "sigma is the skew of Seiler et al. (2020)"


# --------------------------------------------------------------------------
# results
# --------------------------------------------------------------------------
class _Result:
    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-able dict (non-finite floats as "inf"/"-inf"/"nan")."""
        return to_jsonable(dataclasses.asdict(self))


@dataclass(frozen=True)
class ClassicalMargins(_Result):
    """Gain, phase and delay margins of a SISO loop (see module docstring).

    Attributes
    ----------
    status : str
        ``"stable"`` or ``"unstable"`` (nominal closed loop). When
        ``"unstable"`` every margin below is ``None``.
    max_real_pole : float
        Largest real part of the closed-loop poles [1/s] (``-inf`` if the
        loop has no states).
    gain_margin, gain_margin_db, gain_margin_frequency : float or None
        The gain margin nearer to 0 dB: a factor (> 1 upper, < 1 lower),
        in dB (negative for a lower margin), and its phase-crossover
        frequency [rad/s]. ``inf`` / ``inf`` dB / ``nan`` frequency when the
        loop has no phase crossover at all.
    gain_margin_upper, gain_margin_upper_frequency : float or None
        Smallest critical gain above 1 (``inf`` if none) and its frequency.
    gain_margin_lower, gain_margin_lower_frequency : float or None
        Largest critical gain below 1 (``0.0`` if none) and its frequency.
    phase_margin_deg, phase_margin_frequency : float or None
        Phase margin of least magnitude [deg] and its gain crossover [rad/s]
        (``inf`` / ``nan`` if ``|L|`` never crosses 1).
    delay_margin_s, delay_margin_frequency : float or None
        ``min_k PM_k^+ / w_k`` [s] and the crossover attaining it.
    gain_crossovers, phase_margins_deg : tuple of float
        All gain crossovers [rad/s] and ``PM_k`` [deg] at each.
    phase_crossovers, critical_gains : tuple of float
        All phase crossovers [rad/s] and the critical gains there.
    """

    status: str
    max_real_pole: float
    gain_margin: float | None = None
    gain_margin_db: float | None = None
    gain_margin_frequency: float | None = None
    gain_margin_upper: float | None = None
    gain_margin_upper_frequency: float | None = None
    gain_margin_lower: float | None = None
    gain_margin_lower_frequency: float | None = None
    phase_margin_deg: float | None = None
    phase_margin_frequency: float | None = None
    delay_margin_s: float | None = None
    delay_margin_frequency: float | None = None
    gain_crossovers: tuple[float, ...] = ()
    phase_margins_deg: tuple[float, ...] = ()
    phase_crossovers: tuple[float, ...] = ()
    critical_gains: tuple[float, ...] = ()

    @property
    def stable(self) -> bool:
        """True iff the nominal closed loop is stable."""
        return self.status == "stable"


@dataclass(frozen=True)
class DiskMargin(_Result):
    """Disk margin and the gain/phase margins of its disk.

    Attributes
    ----------
    status : str
        ``"stable"`` or ``"unstable"``; when unstable all numbers are None.
    loop : str
        ``"siso"`` (SISO loop, or one channel of a MIMO loop with the others
        closed), ``"mimo"`` (multi-loop) or ``"input-output"``
        (simultaneous perturbations at plant input and output).
    channel : int or None
        Channel of a loop-at-a-time margin (the worst one when computed over
        all channels).
    sigma : float
        Skew.
    alpha : float or None
        Disk margin (exact for SISO; a lower bound, from the mu upper bound,
        otherwise -- see ``exact``).
    alpha_upper : float or None
        Upper bound on the disk margin (``1 / mu_lower`` at the worst
        frequency); equal to ``alpha`` for SISO.
    exact : bool
        True when ``alpha`` is the exact margin (SISO, or mu bound known to
        be tight: at most three scalar blocks).
    frequency : float or None
        Worst-case frequency [rad/s] after refinement (may be ``inf``).
    grid_alpha, grid_frequency : float or None
        The grid minimum before refinement.
    gain_margin_min, gain_margin_max : float or None
        Real-axis intercepts ``[gmin, gmax]`` of the disk (factors).
    gain_margin_min_db, gain_margin_max_db : float or None
        The same in dB (``-inf`` when ``gmin <= 0``, ``inf`` when unbounded).
    phase_margin_deg : float or None
        Disk phase margin [deg].
    method : str
        How ``alpha`` was computed.
    per_channel : tuple of DiskMargin
        The loop-at-a-time margins of every channel when the worst one was
        asked for; empty otherwise.
    """

    status: str
    loop: str
    channel: int | None
    sigma: float
    alpha: float | None = None
    alpha_upper: float | None = None
    exact: bool = True
    frequency: float | None = None
    grid_alpha: float | None = None
    grid_frequency: float | None = None
    gain_margin_min: float | None = None
    gain_margin_max: float | None = None
    gain_margin_min_db: float | None = None
    gain_margin_max_db: float | None = None
    phase_margin_deg: float | None = None
    method: str = ""
    per_channel: tuple[DiskMargin, ...] = ()

    @property
    def stable(self) -> bool:
        """True iff the nominal closed loop is stable."""
        return self.status == "stable"


@dataclass(frozen=True)
class SigmaData(_Result):
    """Singular values of S and T of one loop over a frequency grid.

    Attributes
    ----------
    omega : ndarray, shape (N,)
        Frequencies [rad/s].
    sigma_S, sigma_T : ndarray, shape (N, m)
        Singular values of ``S(jw)`` and ``T(jw)``, descending.
    peak_S, peak_T : float
        Grid maxima of the largest singular value (grid estimates of the
        H-infinity norms).
    peak_S_frequency, peak_T_frequency : float
        Where they occur [rad/s].
    """

    omega: np.ndarray
    sigma_S: np.ndarray
    sigma_T: np.ndarray
    peak_S: float
    peak_T: float
    peak_S_frequency: float
    peak_T_frequency: float


@dataclass(frozen=True)
class LoopResponse(_Result):
    """Bode and Nyquist data of a SISO loop over a grid.

    Attributes
    ----------
    omega : ndarray
        Frequencies [rad/s].
    magnitude_db, phase_deg : ndarray
        Bode magnitude [dB] and unwrapped phase [deg].
    real, imag : ndarray
        Nyquist plot (positive frequencies).
    """

    omega: np.ndarray
    magnitude_db: np.ndarray
    phase_deg: np.ndarray
    real: np.ndarray
    imag: np.ndarray


# --------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------
def _as_ss(L: Any, name: str = "L") -> control.StateSpace:
    if isinstance(L, control.TransferFunction):
        L = control.ss(L)
    if not isinstance(L, control.StateSpace):
        raise ParameterError(
            f"{name}: expected a control.StateSpace (or TransferFunction), got "
            f"{type(L).__name__}"
        )
    if not L.isctime():
        raise ParameterError(f"{name}: must be continuous time, got dt={L.dt}")
    return L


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
    sigma = float(sigma)
    if not math.isfinite(sigma):
        raise ParameterError(f"sigma: must be finite, got {sigma} ({_SKEW_MAX_NOTE})")
    return sigma


def _freqresp(sys: control.StateSpace, w: np.ndarray) -> np.ndarray:
    """Frequency response at ``j w`` as an array of shape (N, p, m)."""
    w = np.atleast_1d(np.asarray(w, dtype=float))
    with np.errstate(all="ignore"), warnings.catch_warnings():
        # a pole on the imaginary axis (an integrator at w = 0) gives inf/nan,
        # which the callers handle explicitly
        warnings.filterwarnings("ignore", message="singular matrix in frequency response")
        H = np.asarray(sys.horner(1j * w))
    return np.moveaxis(H, -1, 0)


def _siso_resp(L: control.StateSpace, w: np.ndarray) -> np.ndarray:
    return _freqresp(L, w)[:, 0, 0]


def _characteristic_frequencies(*systems: control.StateSpace, damping: bool = False):
    """Pole (and SISO zero) frequencies ``|z|`` and ``|Im z|``; with ``damping=True`` also the
    damping ratio ``-Re z / |z|`` of the root each frequency comes from (as a second array)."""
    freqs: list[float] = []
    zetas: list[float] = []
    for sys in systems:
        lam = list(np.linalg.eigvals(sys.A)) if sys.nstates else []
        if sys.ninputs == 1 and sys.noutputs == 1 and sys.nstates:
            try:
                lam += list(control.zeros(sys))
            except Exception:  # pragma: no cover - zeros are only a grid hint
                pass
        for z in lam:
            zeta = abs(z.real) / abs(z) if abs(z) > 0 else 1.0
            for f in (abs(z), abs(z.imag)):
                if np.isfinite(f) and f > 1e-12:
                    freqs.append(float(f))
                    zetas.append(float(zeta))
    if damping:
        return np.asarray(freqs), np.asarray(zetas)
    return np.asarray(freqs)


def _default_grid(*systems: control.StateSpace, points_per_decade: int = _GRID_POINTS_PER_DECADE) -> np.ndarray:
    """Dense log grid covering every pole/zero frequency by 3 decades.

    Each pole/zero magnitude and imaginary part is added to the grid with
    close neighbours, so lightly damped resonances are not stepped over.
    """
    f = _characteristic_frequencies(*systems)
    if f.size:
        lo = math.floor(math.log10(f.min())) - 3
        hi = math.ceil(math.log10(f.max())) + 3
    else:
        lo, hi = -3, 3
    n = int((hi - lo) * points_per_decade) + 1
    return _with_resonances(np.logspace(lo, hi, n), f)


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
    """
    if omega is None:
        return _default_grid(*systems)
    w = _check_grid(omega)
    f, zeta = _characteristic_frequencies(*systems, damping=True)
    wp = w[w > 0]
    step = float(np.max(wp[1:] / wp[:-1]) - 1.0) if wp.size > 1 else math.inf
    keep = (2.0 * zeta < step) & (f >= w.min()) & (f <= w.max())
    return _with_resonances(w, f[keep])


def _check_grid(omega: Any) -> np.ndarray:
    w = np.unique(np.asarray(omega, dtype=float).ravel())
    if w.size < 3 or not np.all(np.isfinite(w)) or np.any(w < 0):
        raise ParameterError(
            "omega: need at least 3 finite, non-negative frequencies [rad/s]"
        )
    return w


def _closed_loop_matrix(L: control.StateSpace, k: float = 1.0) -> np.ndarray | None:
    """``A_cl`` of ``feedback(k L, I)``: with ``u = r - y``, ``(I + k D) u = r - k C x``, so
    ``A_cl = A - k B (I + k D)^-1 C``; None when ``I + k D`` is singular (the loop is not well posed)."""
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


def nominally_stable(L: Any) -> tuple[bool, np.ndarray]:
    """Is the nominal closed loop ``feedback(L, I)`` stable?

    Parameters
    ----------
    L : control.StateSpace
        Square continuous-time loop transfer (negative feedback).

    Returns
    -------
    stable : bool
        True iff every closed-loop pole has ``Re(p) < -tol`` with
        ``tol = STABILITY_RTOL * max(1, ||A_cl||_2)``, and ``I + D`` is
        invertible. Poles of the *realisation* are used, so hidden
        (uncontrollable or unobservable) modes of ``L`` count -- that is
        internal stability of the interconnection ``L`` was built from.
    poles : ndarray of complex
        The closed-loop poles (empty for a static loop or an ill-posed one).
    """
    L = _as_ss(L)
    _check_square(L)
    Acl = _closed_loop_matrix(L)
    if Acl is None:
        return False, np.zeros(0, dtype=complex)
    if not Acl.size:
        return True, np.zeros(0, dtype=complex)
    poles = np.linalg.eigvals(Acl)
    tol = STABILITY_RTOL * max(1.0, float(np.linalg.norm(Acl, 2)))
    return bool(np.all(poles.real < -tol)), poles


def _max_real(poles: np.ndarray) -> float:
    return float(np.max(poles.real)) if poles.size else -math.inf


# --------------------------------------------------------------------------
# classical margins
# --------------------------------------------------------------------------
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
    transfer function, which can be inaccurate for stiff loops)."""
    try:
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore")
            out = control.stability_margins(L, returnall=True)
        return [float(x) for x in np.atleast_1d(out[4])], [float(x) for x in np.atleast_1d(out[3])]
    except Exception:  # pragma: no cover - only a cross-check
        return [], []


def classical_margins(L: Any, *, omega: Any = None) -> ClassicalMargins:
    """Gain, phase and delay margins of a SISO loop, all crossovers.

    Parameters
    ----------
    L : control.StateSpace
        SISO continuous-time loop transfer (negative feedback).
    omega : array_like, optional
        Search grid [rad/s]; default a dense log grid (100 points/decade,
        3 decades beyond the pole/zero frequencies, extra points at every
        pole/zero frequency); a given grid is augmented with points next
        to every pole/zero frequency inside it (:func:`frequency_grid`). Crossovers are sign changes on the grid,
        refined by Brent's method; two crossovers closer than one grid step
        that cancel in sign are missed by the grid, but recovered if
        ``control.stability_margins(L, returnall=True)`` (polynomial
        roots) finds them: its crossovers are verified and merged in.

    Returns
    -------
    ClassicalMargins
        ``status="unstable"`` with ``None`` margins if the nominal closed
        loop is not stable.
    """
    L = _as_ss(L)
    _check_siso(L)
    stable, poles = nominally_stable(L)
    if not stable:
        return ClassicalMargins(status="unstable", max_real_pole=_max_real(poles))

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
        if x > 0 and not any(abs(x - y) <= 1e-6 * x for y in wg) and abs(logmag(x)) < 1e-6:
            wg.append(x)
    for x in pc_wp:
        if x > 0 and math.isfinite(x) and not any(abs(x - y) <= 1e-6 * x for y in wp_all):
            wp_all.append(x)
    wg.sort()
    wp_all.sort()
    wp: list[float] = []
    kc: list[float] = []
    for x in wp_all:
        h = _siso_resp(L, np.array([x]))[0]
        if np.isfinite(h) and h.real < 0 and abs(h.imag) <= 1e-6 * abs(h):
            wp.append(x)
            kc.append(float(-1.0 / h.real))
    # w = 0 and w = inf, when L is finite, real and negative there
    h0 = _siso_resp(L, np.array([0.0]))[0]
    # |L(0)| beyond DC_INTEGRATOR_GAIN is integral action (a pole at, or within round-off of, s = 0), below its
    # inverse a zero there: the "critical gain" -1/L(0) (below 1e-10, above 1e10) is then an artefact of where
    # round-off put that pole or zero, not a margin, and w = 0 is not counted as a phase crossover
    dc_ok = 1.0 / DC_INTEGRATOR_GAIN < abs(h0) < DC_INTEGRATOR_GAIN
    if np.isfinite(h0) and dc_ok and abs(h0.imag) <= 1e-12 * max(1.0, abs(h0)) and h0.real < 0:
        wp.insert(0, 0.0)
        kc.insert(0, float(-1.0 / h0.real))
    dinf = float(np.asarray(L.D)[0, 0])
    if dinf < 0:
        wp.append(math.inf)
        kc.append(-1.0 / dinf)

    up = [(k, x) for k, x in zip(kc, wp) if k > 1.0]
    low = [(k, x) for k, x in zip(kc, wp) if k < 1.0]
    k_up, w_up = min(up) if up else (math.inf, math.nan)
    k_low, w_low = max(low) if low else (0.0, math.nan)
    db_up = 20 * math.log10(k_up) if math.isfinite(k_up) else math.inf
    db_low = 20 * math.log10(k_low) if k_low > 0 else -math.inf
    if abs(db_low) < abs(db_up):
        gm, gm_db, gm_w = k_low, db_low, w_low
    else:
        gm, gm_db, gm_w = k_up, db_up, w_up

    pms: list[float] = []
    taus: list[float] = []
    for x in wg:
        h = _siso_resp(L, np.array([x]))[0]
        pm = _wrap180(math.degrees(math.atan2(h.imag, h.real)) + 180.0)
        pms.append(pm)
        taus.append(math.radians(pm % 360.0) / x)
    if wg:
        i = int(np.argmin(np.abs(pms)))
        pm, pm_w = pms[i], wg[i]
        j = int(np.argmin(taus))
        tau, tau_w = taus[j], wg[j]
    else:
        pm, pm_w, tau, tau_w = math.inf, math.nan, math.inf, math.nan

    return ClassicalMargins(
        status="stable",
        max_real_pole=_max_real(poles),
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
    K = np.eye(m)
    K[channel, channel] = 0.0
    cl = control.feedback(L, control.ss([], [], [], K), sign=-1)
    return cl[channel, channel]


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
    """Largest real part of the poles of ``feedback(k L, I)`` (inf when ``I + k D`` is singular)."""
    Acl = _closed_loop_matrix(L, k)
    if Acl is None:
        return math.inf
    return float(np.max(np.linalg.eigvals(Acl).real)) if Acl.size else -math.inf


def uniform_gain_margin(L: Any, *, k_max: float = 1e4, points_per_decade: int = 20) -> dict[str, float | str | None]:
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
    dict
        ``status`` ("stable"/"unstable"), ``k_lower``, ``k_upper`` (0 and
        inf when none is found within ``1/k_max .. k_max``, with
        ``searched_to``), and both in dB.
    """
    L = _as_ss(L)
    _check_square(L)
    if not (isinstance(k_max, (int, float)) and k_max > 1):
        raise ParameterError(f"k_max: must be a number > 1; got {k_max!r}")
    stable, _ = nominally_stable(L)
    if not stable:
        return {"status": "unstable", "k_lower": None, "k_upper": None, "k_lower_db": None, "k_upper_db": None,
                "searched_to": k_max}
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
    return {"status": "stable", "k_lower": found["lower"], "k_upper": found["upper"],
            "k_lower_db": _db(found["lower"]), "k_upper_db": _db(found["upper"]), "searched_to": k_max}


# --------------------------------------------------------------------------
# disk margins
# --------------------------------------------------------------------------
def disk_gain_phase(alpha: float, sigma: float = 0.0) -> tuple[float, float, float]:
    """Gain and phase margins of the disk ``D(alpha, sigma)``.

    Parameters
    ----------
    alpha : float
        Disk size (>= 0, may be ``inf``).
    sigma : float
        Skew.

    Returns
    -------
    gmin, gmax : float
        Real-axis intercepts (``gmin`` clipped at 0: a disk reaching the
        origin or beyond allows the gain to drop to zero; ``gmax = inf`` when
        ``(1 + sigma) alpha / 2 >= 1``).
    phase_margin_deg : float
        ``arccos((1 + gmin gmax) / (gmin + gmax))`` in degrees (``arccos
        gmin`` when ``gmax = inf``), 180 when the unit circle lies inside.
    """
    alpha = float(alpha)
    sigma = float(sigma)
    if math.isinf(alpha):
        return 0.0, math.inf, 180.0
    a_lo = 1.0 - (1.0 - sigma) * alpha / 2.0
    b_lo = 1.0 + (1.0 + sigma) * alpha / 2.0
    a_hi = 1.0 + (1.0 - sigma) * alpha / 2.0
    b_hi = 1.0 - (1.0 + sigma) * alpha / 2.0
    eps = 1e-12  # snap round-off at the boundary cases (e.g. alpha = 2, sigma = 0)
    gmin_raw = a_lo / b_lo if b_lo > 0 else -math.inf
    if abs(a_lo) <= eps:
        gmin_raw = 0.0
    gmax = a_hi / b_hi if b_hi > eps else math.inf
    if gmax < 0:  # pragma: no cover - excluded by b_hi > 0 (a_hi > 0 for sigma <= 1)
        gmax = math.inf
    if math.isinf(gmax):
        c = gmin_raw
    else:
        c = (1.0 + gmin_raw * gmax) / (gmin_raw + gmax)
    pm = math.degrees(math.acos(c)) if abs(c) <= 1.0 else 180.0
    return max(gmin_raw, 0.0), gmax, pm


def _db(x: float) -> float:
    if x <= 0.0:
        return -math.inf
    if math.isinf(x):
        return math.inf
    return 20.0 * math.log10(x)


def _worst_frequency(
    mu_of_w, w: np.ndarray, vals: np.ndarray, refine: bool, n_candidates: int = 3
) -> tuple[float, float, float, float]:
    """Maximise ``mu_of_w`` over ``w`` (grid values ``vals``, then refine in
    log10 w). Returns (mu_best, w_best, mu_grid, w_grid).
    """
    vals = np.where(np.isnan(vals), math.inf, vals)
    k0 = int(np.argmax(vals))
    mu_grid, w_grid = float(vals[k0]), float(w[k0])
    best_mu, best_w = mu_grid, w_grid
    if not refine or not math.isfinite(mu_grid):
        return best_mu, best_w, mu_grid, w_grid
    # local maxima of the grid values, largest first
    interior = [k for k in range(len(w)) if (k == 0 or vals[k] >= vals[k - 1]) and (k == len(w) - 1 or vals[k] >= vals[k + 1])]
    interior.sort(key=lambda k: -vals[k])
    for k in interior[:n_candidates]:
        lo = w[max(k - 1, 0)]
        hi = w[min(k + 1, len(w) - 1)]
        if lo <= 0.0:
            lo = hi * 1e-3 if hi > 0 else 0.0
        if hi <= lo or lo <= 0.0:
            continue
        res = optimize.minimize_scalar(
            lambda t: -mu_of_w(10.0**t),
            bounds=(math.log10(lo), math.log10(hi)),
            method="bounded",
            options={"xatol": 1e-6},
        )
        if -res.fun > best_mu:
            best_mu, best_w = float(-res.fun), float(10.0**res.x)
    return best_mu, best_w, mu_grid, w_grid


def _disk_from_M(
    M_of_w,
    M_inf: np.ndarray,
    w: np.ndarray,
    *,
    sigma: float,
    refine: bool,
    loop: str,
    channel: int | None,
    n_blocks: int,
    method: str,
) -> DiskMargin:
    grid = np.unique(np.concatenate([[0.0], w]))
    Mg = M_of_w(grid)
    grid_vals, grid_logd = _mu_upper_grid(Mg)

    finite_vals = grid_vals[np.isfinite(grid_vals)]
    best = [float(finite_vals.max()) if finite_vals.size else -math.inf]  # largest bound evaluated so far

    def mu(x: float) -> float:
        Mx = M_of_w(np.array([x]))[0]
        if grid_logd is None:  # AB13MD (at most three blocks) or SISO: cheap enough as it is
            return _mu_upper(Mx)
        # D scaling: as on the grid (mu.mu_upper_grid), a cheap bound that cannot raise the sup is returned as
        # it is -- at the scaling of the nearest grid point or at the Osborne scaling -- and BFGS (warm-started
        # from the nearest grid point's scaling) runs only where the cheap bound exceeds the best value so far
        k = int(np.argmin(np.abs(np.log(np.maximum(grid, 1e-300)) - math.log(max(x, 1e-300)))))
        cheap = float(min(scaled_sigma(Mx[None], grid_logd[k][None])[0],
                          scaled_sigma(Mx[None], osborne_log_scaling(Mx[None]))[0], np.linalg.norm(Mx, 2)))
        if cheap <= best[0]:
            return cheap
        val = _mu_upper(Mx, grid_logd[k])
        best[0] = max(best[0], val)
        return val

    mu_best, w_best, mu_grid, w_grid = _worst_frequency(mu, grid, grid_vals, refine)
    mu_inf = _mu_upper(M_inf)
    if mu_inf > mu_best:
        mu_best, w_best = mu_inf, math.inf
        if mu_inf > mu_grid:
            mu_grid, w_grid = mu_inf, math.inf
    alpha = 1.0 / mu_best if mu_best > 0 else math.inf
    grid_alpha = 1.0 / mu_grid if mu_grid > 0 else math.inf
    exact = n_blocks <= 3
    if n_blocks == 1:
        alpha_upper = alpha
    else:
        Mw = M_inf if math.isinf(w_best) else M_of_w(np.array([w_best]))[0]
        mlow = _mu_lower(Mw, target=mu_best)
        alpha_upper = 1.0 / mlow if mlow > 0 else math.inf
        alpha_upper = max(alpha_upper, alpha)
    gmin, gmax, pm = disk_gain_phase(alpha, sigma)
    return DiskMargin(
        status="stable",
        loop=loop,
        channel=channel,
        sigma=sigma,
        alpha=alpha,
        alpha_upper=alpha_upper,
        exact=exact,
        frequency=w_best,
        grid_alpha=grid_alpha,
        grid_frequency=w_grid,
        gain_margin_min=gmin,
        gain_margin_max=gmax,
        gain_margin_min_db=_db(gmin),
        gain_margin_max_db=_db(gmax),
        phase_margin_deg=pm,
        method=method,
    )


def _sensitivity(L: control.StateSpace) -> control.StateSpace:
    m = L.ninputs
    return control.feedback(control.ss([], [], [], np.eye(m)), L, sign=-1)


def disk_margin(
    L: Any,
    *,
    sigma: float = 0.0,
    omega: Any = None,
    refine: bool = True,
    loop: Literal["siso", "mimo"] = "siso",
    channel: int | None = None,
) -> DiskMargin:
    """Disk margin of a loop (Seiler, Packard & Gahinet 2020).

    Parameters
    ----------
    L : control.StateSpace
        Square loop transfer (negative feedback).
    sigma : float
        Skew: 0 balanced, +1 S-based, -1 T-based.
    omega : array_like, optional
        Frequency grid [rad/s]; default a dense log grid around the
        closed-loop pole frequencies; a given grid is augmented with points
        next to every closed-loop pole frequency inside it (:func:`frequency_grid`).
        ``w = 0`` and ``w = inf`` are always checked.
    refine : bool
        Refine the worst frequency between grid points (bounded
        :func:`scipy.optimize.minimize_scalar` in ``log10 w`` around the
        three largest local maxima of the grid).
    loop : {"siso", "mimo"}
        ``"siso"``: loop-at-a-time (for a MIMO ``L``, channel ``channel``
        with the others closed -- :func:`loop_at_a_time` -- or, when
        ``channel`` is None, the worst channel, all in ``per_channel``).
        ``"mimo"``: multi-loop, independent disk factors in every channel
        simultaneously, ``alpha = 1 / sup_w mu(S + (sigma - 1)/2 I)``.
    channel : int, optional
        Channel for ``loop="siso"`` on a MIMO loop.

    Returns
    -------
    DiskMargin
        ``status="unstable"`` with ``None`` numbers when the nominal closed
        loop is not stable.
    """
    L = _as_ss(L)
    m = _check_square(L)
    sigma = _check_sigma(sigma)
    if loop not in ("siso", "mimo"):
        raise ParameterError(f"loop: must be 'siso' or 'mimo', got {loop!r}")
    stable, _ = nominally_stable(L)
    if not stable:
        return DiskMargin(status="unstable", loop=loop, channel=channel, sigma=sigma)
    if loop == "siso" and m > 1:
        if channel is not None:
            Li = loop_at_a_time(L, channel)
            r = disk_margin(Li, sigma=sigma, omega=omega, refine=refine, loop="siso")
            return dataclasses.replace(r, channel=int(channel))
        per = tuple(
            disk_margin(L, sigma=sigma, omega=omega, refine=refine, loop="siso", channel=i)
            for i in range(m)
        )
        worst = min(per, key=lambda r: r.alpha)
        return dataclasses.replace(worst, per_channel=per)

    S = _sensitivity(L)
    w = frequency_grid(omega, S)
    shift = (sigma - 1.0) / 2.0 * np.eye(m)

    def M_of_w(x: np.ndarray) -> np.ndarray:
        return _freqresp(S, x) + shift[None, :, :]

    M_inf = np.linalg.inv(np.eye(m) + np.asarray(L.D, dtype=float)) + shift
    if m == 1:
        method = "exact SISO: 1 / sup_w |S + (sigma-1)/2|"
        lp = "siso"
    else:
        method = (
            "multi-loop: 1 / sup_w mu_upper(S + (sigma-1)/2 I), mu upper bound by "
            + ("SLICOT AB13MD (3 channels or fewer), D-scaling above" if AB13MD_AVAILABLE else "D-scaling (scipy)")
        )
        lp = "mimo"
    return _disk_from_M(
        M_of_w, M_inf, w, sigma=sigma, refine=refine, loop=lp,
        channel=(channel if m == 1 else None), n_blocks=m, method=method,
    )


def simultaneous_disk_margin(
    P: Any,
    K: Any,
    *,
    sigma: float = 0.0,
    omega: Any = None,
    refine: bool = True,
) -> DiskMargin:
    """Disk margin for simultaneous perturbations at plant input and output.

    K is in the negative-feedback convention (u = -K y). The KKV loop's
    :func:`kkv_analysis.linear.loops.plant_and_controller` returns K with u = +K y,
    so pass ``-K`` (with ``+K`` the nominal loop is reported unstable).

    The loop ``L_i = K P`` / ``L_o = P K`` alone cannot express this (both
    ends of the plant are perturbed), so the plant and controller are
    passed. Independent disk factors ``f = 1 + delta / (1 - c delta)``,
    ``c = (1 + sigma)/2``, multiply every plant input (``n_u`` of them) and
    every plant output (``n_y``). Pulling the ``delta`` out (input:
    ``u_p = u_c + w_i``, ``z_i = u_c + c w_i``; output: ``y_m = y_p + w_o``,
    ``z_o = y_p + c w_o``; ``u_c = -K y_m``, ``y_p = P u_p``) gives

        ``M = [[S_i + (sigma-1)/2 I,  -K S_o      ],
               [S_o P,                 S_o + (sigma-1)/2 I]]``

    with ``S_i = (I + K P)^-1``, ``S_o = (I + P K)^-1``
    (``-K S_o = -S_i K = -feedback(K, P)``, ``S_o P = feedback(P, K)``).
    ``alpha = 1 / sup_w mu(M)`` for ``Delta = diag(delta_1..delta_{nu+ny})``.
    With more than three scalar blocks the D-scaling bound on ``mu`` need not
    be tight, so ``alpha`` is reported as a **lower bound** (``exact=False``)
    with ``alpha_upper`` from a ``mu`` lower bound at the worst frequency.

    Parameters
    ----------
    P : control.StateSpace
        Plant, ``n_y x n_u``.
    K : control.StateSpace
        Controller, ``n_u x n_y`` (negative feedback ``u = -K y``).
    sigma, omega, refine
        As in :func:`disk_margin`.

    Returns
    -------
    DiskMargin
        ``loop="input-output"``.
    """
    P = _as_ss(P, "P")
    K = _as_ss(K, "K")
    if K.ninputs != P.noutputs or K.noutputs != P.ninputs:
        raise ParameterError(
            f"K: must be {P.ninputs}x{P.noutputs} for a {P.noutputs}x{P.ninputs} plant, "
            f"got {K.noutputs}x{K.ninputs}"
        )
    sigma = _check_sigma(sigma)
    Li = K * P
    stable, _ = nominally_stable(Li)
    if not stable:
        return DiskMargin(status="unstable", loop="input-output", channel=None, sigma=sigma)
    nu, ny = P.ninputs, P.noutputs
    Si = _sensitivity(Li)
    So = _sensitivity(P * K)
    KSo = control.feedback(K, P, sign=-1)
    SoP = control.feedback(P, K, sign=-1)
    c = (sigma - 1.0) / 2.0

    def M_of_w(x: np.ndarray) -> np.ndarray:
        top = np.concatenate([_freqresp(Si, x) + c * np.eye(nu), -_freqresp(KSo, x)], axis=2)
        bot = np.concatenate([_freqresp(SoP, x), _freqresp(So, x) + c * np.eye(ny)], axis=2)
        return np.concatenate([top, bot], axis=1)

    Dp = np.asarray(P.D, dtype=float)
    Dk = np.asarray(K.D, dtype=float)
    Si_inf = np.linalg.inv(np.eye(nu) + Dk @ Dp)
    So_inf = np.linalg.inv(np.eye(ny) + Dp @ Dk)
    M_inf = np.vstack([
        np.hstack([Si_inf + c * np.eye(nu), -Dk @ So_inf]),
        np.hstack([So_inf @ Dp, So_inf + c * np.eye(ny)]),
    ])
    w = frequency_grid(omega, Si, So)
    n = nu + ny
    method = (
        "input-output: 1 / sup_w mu_upper(M), M as documented, mu upper bound by "
        + ("SLICOT AB13MD (3 channels or fewer), D-scaling above" if AB13MD_AVAILABLE else "D-scaling (scipy)")
        + ("" if n <= 3 else "; alpha is a lower bound on the disk margin")
    )
    return _disk_from_M(
        M_of_w, M_inf, w, sigma=sigma, refine=refine, loop="input-output",
        channel=None, n_blocks=n, method=method,
    )


# --------------------------------------------------------------------------
# report data
# --------------------------------------------------------------------------
def sigma_plot_data(L: Any, omega: Any) -> SigmaData:
    """Singular values of ``S = (I + L)^-1`` and ``T = I - S`` over ``omega``.

    Parameters
    ----------
    L : control.StateSpace
        Square loop transfer at one loop point (``K P`` at the plant input,
        ``P K`` at the plant output).
    omega : array_like
        Frequencies [rad/s].

    Returns
    -------
    SigmaData
    """
    L = _as_ss(L)
    m = _check_square(L)
    w = _check_grid(omega)
    S = _sensitivity(L)
    Sj = _freqresp(S, w)
    Tj = np.eye(m)[None, :, :] - Sj
    sS = np.linalg.svd(Sj, compute_uv=False)
    sT = np.linalg.svd(Tj, compute_uv=False)
    iS = int(np.argmax(sS[:, 0]))
    iT = int(np.argmax(sT[:, 0]))
    return SigmaData(
        omega=w, sigma_S=sS, sigma_T=sT,
        peak_S=float(sS[iS, 0]), peak_T=float(sT[iT, 0]),
        peak_S_frequency=float(w[iS]), peak_T_frequency=float(w[iT]),
    )


def loop_response(L: Any, omega: Any) -> LoopResponse:
    """Bode and Nyquist data of a SISO loop (one channel: use
    :func:`loop_at_a_time` first).

    Parameters
    ----------
    L : control.StateSpace
        SISO loop transfer.
    omega : array_like
        Frequencies [rad/s] (> 0).

    Returns
    -------
    LoopResponse
    """
    L = _as_ss(L)
    _check_siso(L)
    w = _check_grid(omega)
    w = w[w > 0]
    H = _siso_resp(L, w)
    with np.errstate(divide="ignore"):
        mag = 20.0 * np.log10(np.abs(H))
    phase = np.degrees(np.unwrap(np.angle(H)))
    return LoopResponse(omega=w, magnitude_db=mag, phase_deg=phase, real=H.real, imag=H.imag)


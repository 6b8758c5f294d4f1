"""Rigorous certifiers for the proof audit: interval branch-and-bound, exact identities, interval Newton, exact PD.

These are what turn a verdict of the audit from "checked on samples" into ``proven`` or ``counterexample``
(the grades of :mod:`kkv_analysis.evidence`):

* :func:`certify` proves ``f(x) <= 0`` for every ``x`` of a box by interval branch-and-bound with
  python-flint's ``arb`` balls (rigorous outward rounding), or finds the smallest sub-box where it fails
  with a point re-evaluated in high precision that violates it, or says ``undecided`` with the volume it
  could not resolve when its budget (boxes and seconds, both bounded) runs out.
  ``f`` is written with the interval-aware functions of :data:`iv` (``iv.sin``, ``iv.tanh``, ``iv.sqrt``,
  ``iv.abs``, ...), which work on floats, on ``arb`` balls and on the first-order jets the certifier uses
  for monotonicity and the mean-value form; decimal constants that must be exact (a printed 0.2785) are
  written ``iv.exact("0.2785")``.
* :func:`check_identity` decides with sympy whether two expressions are identical: ``identical`` when
  their difference simplifies to 0, ``different`` when a rational point is exhibited where the difference,
  evaluated to 50 significant digits, is not 0, else ``undecided``.
* :func:`enclose_root` encloses the root of a scalar function by interval Newton (``arb``), with a proof
  of existence and uniqueness when the Newton image falls inside the interval.
* :func:`check_positive_definite` decides ``M > 0`` for a symmetric matrix in exact rational arithmetic
  (``fmpq``; an LDL^T factorisation without pivoting, whose pivots are all positive iff ``M > 0``), and
  when it is not returns a rational vector ``v`` with ``v^T M v <= 0`` exactly.

Why hand-written: python-flint provides the rigorous ball arithmetic and exact rationals but no
branch-and-bound, no interval Newton driver and no LDL^T over ``fmpq``; each of those is a few dozen
lines here, and no maintained Python package offers them on ``arb`` (mpmath's ``iv`` has neither, and
its intervals are slower and lack a mean-value form).
"""

from __future__ import annotations

import heapq
import itertools
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

from flint import arb, ctx, fmpq

from ..errors import ParameterError
from ..linear.exact import ldl_exact, to_fmpq
from ..parameters import shown

__all__ = [
    "CERTIFY_STATUSES",
    "CertifyError",
    "CertifyResult",
    "IdentityResult",
    "PositiveDefiniteResult",
    "RootEnclosure",
    "certify",
    "check_identity",
    "check_positive_definite",
    "enclose_root",
    "iv",
]

#: What :func:`certify` can answer.
CERTIFY_STATUSES = ("proven", "counterexample", "undecided")

#: Hard caps on a certifier's budget: no call may ask for more (a run that cannot succeed ends in bounded time).
MAX_BOXES_CAP = 2_000_000
MAX_SECONDS_CAP = 600.0

#: Bits of the working precision of the branch-and-bound, and of the re-evaluation of a counterexample.
WORK_PREC = 64
CHECK_PREC = 256


class CertifyError(ParameterError):
    """A statement the certifier cannot work with (it does not evaluate on interval balls, or returns no number)."""


# ------------------------------------------------------------------------------------------------ jets


class Jet:
    """A first-order jet ``value + sum_i grad[i] dx_i`` over ``arb`` balls (forward-mode differentiation).

    Evaluated on a box, ``value`` encloses ``f`` over the box and ``grad`` encloses its gradient over the
    box, which gives the certifier the monotonicity test and the mean-value form.
    """

    __slots__ = ("value", "grad")

    def __init__(self, value: arb, grad: tuple[arb, ...]):
        self.value = value
        self.grad = grad

    @staticmethod
    def _lift(other: Any, n: int) -> Jet:
        if isinstance(other, Jet):
            return other
        return Jet(_ball(other), (arb(0),) * n)

    def _chain(self, value: arb, slope: arb) -> Jet:
        return Jet(value, tuple(slope * g for g in self.grad))

    def __add__(self, o):
        o = Jet._lift(o, len(self.grad))
        return Jet(self.value + o.value, tuple(a + b for a, b in zip(self.grad, o.grad)))

    __radd__ = __add__

    def __neg__(self):
        return Jet(-self.value, tuple(-g for g in self.grad))

    def __pos__(self):
        return self

    def __sub__(self, o):
        return self + (-Jet._lift(o, len(self.grad)))

    def __rsub__(self, o):
        return Jet._lift(o, len(self.grad)) - self

    def __mul__(self, o):
        o = Jet._lift(o, len(self.grad))
        return Jet(self.value * o.value, tuple(a * o.value + self.value * b for a, b in zip(self.grad, o.grad)))

    __rmul__ = __mul__

    def __truediv__(self, o):
        o = Jet._lift(o, len(self.grad))
        q = self.value / o.value
        return Jet(q, tuple((a - q * b) / o.value for a, b in zip(self.grad, o.grad)))

    def __rtruediv__(self, o):
        return Jet._lift(o, len(self.grad)) / self

    def __pow__(self, k):
        if isinstance(k, int) and not isinstance(k, bool):
            if k == 0:
                return Jet(arb(1), (arb(0),) * len(self.grad))
            if k > 0:
                return self._chain(_pow_ball(self.value, k), k * _pow_ball(self.value, k - 1))
            return 1 / (self ** (-k))
        raise CertifyError(f"a jet can be raised to an integer power only; got exponent {shown(k)} "
                           "(write iv.sqrt, iv.exp(k * iv.log(x)) instead)")


def _pow_ball(x: arb, k: int) -> arb:
    """``x**k`` (integer ``k >= 0``) from the ends of the ball: sign-aware, so an even power is never negative.

    (``arb``'s own power of a ball is computed from its midpoint and radius: ``[0.1, 1]**2`` would reach
    down to -0.39.)
    """
    if k == 0:
        return arb(1)
    if k == 1 or x.rad() == 0:
        return x ** k
    lo, hi = x.lower(), x.upper()
    a, b = lo ** k, hi ** k
    if k % 2 == 0 and x.contains(0):
        return arb(0).union(a.max(b))
    return a.union(b)


def _ball(x: Any) -> arb:
    """An ``arb`` ball of a number (a float is taken as its exact binary value)."""
    if isinstance(x, arb):
        return x
    if isinstance(x, (bool,)) or not isinstance(x, (int, float, fmpq, Fraction)):
        raise CertifyError(f"expected a number or an interval ball; got {shown(x)} of type {type(x).__name__}")
    if isinstance(x, Fraction):
        return arb(fmpq(x.numerator, x.denominator))
    return arb(x)


# ------------------------------------------------------------------------------------------------ namespace


def _unary(name: str, fl: Callable[[float], float], ball: Callable[[arb], arb],
           slope: Callable[[arb, arb], arb] | None) -> Callable[[Any], Any]:
    """One interval-aware function: floats through ``math``, balls through ``arb``, jets by the chain rule."""

    def fn(x: Any) -> Any:
        if isinstance(x, Jet):
            if slope is None:
                raise CertifyError(f"iv.{name} has no derivative rule")
            v = ball(x.value)
            return x._chain(v, slope(x.value, v))
        if isinstance(x, arb):
            return ball(x)
        if isinstance(x, (int, float)) and not isinstance(x, bool):
            return fl(float(x))
        raise CertifyError(f"iv.{name}: expected a float, an arb ball or a jet; got {shown(x)}")

    fn.__name__ = fn.__qualname__ = name
    fn.__doc__ = f"{name} of a float, an ``arb`` ball (rigorous enclosure) or a jet (value and derivative)."
    return fn


def _abs_ball(x: arb) -> arb:
    return abs(x)


def _abs_slope(x: arb, _v: arb) -> arb:
    if x > 0:
        return arb(1)
    if x < 0:
        return arb(-1)
    return arb(0, 1)  # the subgradient set [-1, 1]: |.| is Lipschitz with constant 1


#: A ball that reaches below 0 by at most this fraction of its radius is taken from 0 up by sqrt and log:
#: the overshoot of a box side [0, w] (a ball's radius is rounded up to 30 bits), not a negative argument.
CLIP_FRACTION = 2.0**-24


def _clipped(x: arb) -> arb:
    """``x`` without the rounding overshoot below 0 of a ball whose true range starts at 0 (see CLIP_FRACTION)."""
    if x.lower() < 0 and x.upper() >= 0 and x.lower() >= -x.rad() * CLIP_FRACTION:
        return x.nonnegative_part()
    return x


def _sqrt_slope(x: arb, v: arb) -> arb:
    return 1 / (2 * v)


class _Namespace:
    """The interval-aware functions a statement for :func:`certify` is written with (see the module docstring)."""

    sin = staticmethod(_unary("sin", math.sin, lambda a: a.sin(), lambda a, v: a.cos()))
    cos = staticmethod(_unary("cos", math.cos, lambda a: a.cos(), lambda a, v: -a.sin()))
    tan = staticmethod(_unary("tan", math.tan, lambda a: a.tan(), lambda a, v: 1 + _pow_ball(v, 2)))
    tanh = staticmethod(_unary("tanh", math.tanh, lambda a: a.tanh(), lambda a, v: 1 - _pow_ball(v, 2)))
    sinh = staticmethod(_unary("sinh", math.sinh, lambda a: a.sinh(), lambda a, v: a.cosh()))
    cosh = staticmethod(_unary("cosh", math.cosh, lambda a: a.cosh(), lambda a, v: a.sinh()))
    sech = staticmethod(_unary("sech", lambda t: 1.0 / math.cosh(t), lambda a: a.sech(),
                               lambda a, v: -v * a.tanh()))
    atan = staticmethod(_unary("atan", math.atan, lambda a: a.atan(), lambda a, v: 1 / (1 + _pow_ball(a, 2))))
    atanh = staticmethod(_unary("atanh", math.atanh, lambda a: a.atanh(), lambda a, v: 1 / (1 - _pow_ball(a, 2))))
    exp = staticmethod(_unary("exp", math.exp, lambda a: a.exp(), lambda a, v: v))
    log = staticmethod(_unary("log", math.log, lambda a: _clipped(a).log(), lambda a, v: 1 / _clipped(a)))
    sqrt = staticmethod(_unary("sqrt", math.sqrt, lambda a: _clipped(a).sqrt(), _sqrt_slope))
    abs = staticmethod(_unary("abs", abs, _abs_ball, _abs_slope))

    @staticmethod
    def exact(text: str | int | Fraction) -> arb:
        """A decimal or rational constant as an ``arb`` ball that encloses it exactly (``iv.exact("0.2785")``)."""
        if isinstance(text, Fraction):
            return arb(fmpq(text.numerator, text.denominator))
        if isinstance(text, int) and not isinstance(text, bool):
            return arb(text)
        if not isinstance(text, str):
            raise CertifyError(f"iv.exact: expected a decimal string, an int or a Fraction; got {shown(text)}")
        try:
            f = Fraction(text)
        except ValueError:
            raise CertifyError(f"iv.exact: {text!r} is not a decimal or rational number") from None
        return arb(fmpq(f.numerator, f.denominator))

    @staticmethod
    def pi() -> arb:
        """pi as an ``arb`` ball."""
        return arb.pi()

    def __repr__(self) -> str:
        return "<kkv_analysis.audit.iv: interval-aware functions>"


#: The interval-aware functions: ``iv.sin``, ``iv.cos``, ``iv.tan``, ``iv.tanh``, ``iv.sinh``, ``iv.cosh``,
#: ``iv.sech``, ``iv.atan``, ``iv.atanh``, ``iv.exp``, ``iv.log``, ``iv.sqrt``, ``iv.abs``, ``iv.exact``,
#: ``iv.pi``.
iv = _Namespace()


# ------------------------------------------------------------------------------------------------ boxes


def _check_box(box: Any) -> tuple[tuple[str, ...], tuple[tuple[float, float], ...]]:
    """Names and sides of a box given as a mapping name -> (lo, hi) or a sequence of (lo, hi)."""
    if isinstance(box, Mapping):
        names, sides = tuple(str(k) for k in box), tuple(box.values())
    elif isinstance(box, Sequence) and not isinstance(box, (str, bytes)):
        sides = tuple(box)
        names = tuple(f"x{i}" for i in range(len(sides)))
    else:
        raise ParameterError(f"certify: box must be a mapping name -> (lo, hi) or a sequence of (lo, hi); "
                             f"got {shown(box)}")
    if not sides:
        raise ParameterError("certify: box must have at least one side; got an empty box")
    out = []
    for name, side in zip(names, sides):
        try:
            lo, hi = (float(v) for v in side)
        except (TypeError, ValueError):
            raise ParameterError(f"certify: box side {name!r} must be a pair (lo, hi) of numbers; "
                                 f"got {shown(side)}") from None
        if not (math.isfinite(lo) and math.isfinite(hi)):
            raise ParameterError(f"certify: box side {name!r} must be finite; got ({lo!r}, {hi!r}) "
                                 "(map an unbounded side to a bounded one, e.g. x = t/(1-t))")
        if lo > hi:
            raise ParameterError(f"certify: box side {name!r} is inverted: lo = {lo!r} > hi = {hi!r}; "
                                 "expected lo <= hi")
        out.append((lo, hi))
    return names, tuple(out)


def _volume(sides: Sequence[tuple[float, float]]) -> float:
    """Volume of a box counting only its non-degenerate sides (a point side has measure 1 here)."""
    v = 1.0
    for lo, hi in sides:
        if hi > lo:
            v *= hi - lo
    return v


def _balls(sides: Sequence[tuple[float, float]]) -> list[arb]:
    return [arb.union(arb(lo), arb(hi)) if hi > lo else arb(lo) for lo, hi in sides]


def _jets(sides: Sequence[tuple[float, float]]) -> list[Jet]:
    n = len(sides)
    return [Jet(b, tuple(arb(1) if j == i else arb(0) for j in range(n))) for i, b in enumerate(_balls(sides))]


def _as_ball(value: Any, statement: str) -> arb:
    if isinstance(value, Jet):
        value = value.value
    if isinstance(value, bool) or not isinstance(value, (arb, int, float)):
        raise CertifyError(f"certify: the statement {statement!r} must return a number (f(x) <= 0 is "
                           f"certified); it returned {shown(value)} of type {type(value).__name__}")
    return _ball(value)


def _call(f: Callable, args: Sequence[Any], statement: str) -> Any:
    try:
        return f(*args)
    except CertifyError:
        raise
    except (TypeError, AttributeError) as exc:
        raise CertifyError(
            f"certify: the statement {statement!r} cannot be evaluated on interval balls ({type(exc).__name__}: "
            f"{exc}); write it with the functions of kkv_analysis.audit.iv (iv.sin, iv.tanh, iv.sqrt, "
            "...) and arithmetic operators, not math or numpy") from None
    except (ZeroDivisionError, ValueError, OverflowError):
        return arb.nan()


# ------------------------------------------------------------------------------------------------ certify


@dataclass(frozen=True)
class CertifyResult:
    """What :func:`certify` established about ``f(x) <= 0`` on a box.

    Attributes
    ----------
    status : str
        ``proven`` (every point of the box satisfies it), ``counterexample`` (``point`` violates it, checked
        in ``CHECK_PREC``-bit ball arithmetic) or ``undecided`` (the budget ran out first).
    statement : str
        The statement in words (what was to be proved).
    names : tuple of str
        The box's variable names.
    box : tuple of (float, float)
        The box (each side exactly the floats given).
    method : str
        How it was established, in words.
    boxes : int
        Boxes processed.
    seconds : float
        Wall time spent [s] (reported, never compared in tests).
    max_boxes, max_seconds : int, float
        The budget.
    upper_bound : float or None
        For ``proven``: a rigorous upper bound of ``f`` over the box (the largest upper end of the enclosures
        that decided the sub-boxes, rounded up to a float), <= 0.
    unresolved_volume : float
        For ``undecided``: the volume of the sub-boxes left open; 0 otherwise.
    unresolved_fraction : float
        That volume over the box's volume.
    failing_box : tuple of (float, float) or None
        For ``counterexample``: the smallest sub-box in which it was found (the best-first search ends there);
        for ``undecided``: the open sub-box with the largest upper bound.
    point : tuple of float or None
        For ``counterexample``: the violating point (exact floats).
    value_at_point : str or None
        ``f(point)`` as an ``arb`` ball at ``CHECK_PREC`` bits (its whole ball is > 0).
    reason : str
        Why this status, in words (the budget that ran out, the sub-boxes the function could not be evaluated on).
    """

    status: str
    statement: str
    names: tuple[str, ...]
    box: tuple[tuple[float, float], ...]
    method: str
    boxes: int
    seconds: float
    max_boxes: int
    max_seconds: float
    upper_bound: float | None = None
    unresolved_volume: float = 0.0
    unresolved_fraction: float = 0.0
    failing_box: tuple[tuple[float, float], ...] | None = None
    point: tuple[float, ...] | None = None
    value_at_point: str | None = None
    reason: str = ""

    def __post_init__(self) -> None:
        if self.status not in CERTIFY_STATUSES:
            raise ValueError(f"CertifyResult.status must be one of {CERTIFY_STATUSES}; got {self.status!r}")

    @property
    def proven(self) -> bool:
        return self.status == "proven"

    @property
    def grade(self) -> str:
        """The evidence grade this result supports (``undecided`` supports none beyond ``searched``)."""
        return {"proven": "proven", "counterexample": "counterexample", "undecided": "searched"}[self.status]

    def to_dict(self) -> dict[str, Any]:
        """A JSON-able record (the audit keeps it in an item's evidence)."""
        return {"status": self.status, "statement": self.statement, "region": dict(zip(self.names,
                                                                                       map(list, self.box))),
                "method": self.method, "boxes": self.boxes, "max_boxes": self.max_boxes,
                "max_seconds": self.max_seconds, "upper_bound": self.upper_bound,
                "unresolved_volume": self.unresolved_volume, "unresolved_fraction": self.unresolved_fraction,
                "failing_box": None if self.failing_box is None else dict(zip(self.names, map(list, self.failing_box))),
                "point": None if self.point is None else dict(zip(self.names, self.point)),
                "value_at_point": self.value_at_point, "reason": self.reason}


def _upper_float(b: arb) -> float:
    """A float >= every point of ``b`` (``arb.upper`` rounds outward; float() of it is rounded up once more)."""
    x = float(b.mid()) + float(b.rad())
    for _ in range(64):
        if arb(x) >= b:
            return x
        x = math.nextafter(x, math.inf) if abs(x) < 1e-300 else x + abs(x) * 2.0**-50
    return math.inf


def _bound_box(f: Callable, sides: tuple[tuple[float, float], ...], statement: str
               ) -> tuple[arb, tuple[tuple[float, float], ...]]:
    """An enclosure of max f over the box, and the box reduced by monotonicity (max f is attained on it).

    The natural interval extension, intersected with the mean-value form ``f(c) + sum g_i(X) (X_i - c_i)``;
    along a side where the gradient's enclosure has one sign the side collapses to the end where ``f`` is
    largest (so a statement tight at a corner of the box is decided at the corner itself).
    """
    jet = _call(f, _jets(sides), statement)
    if not isinstance(jet, Jet):  # f ignores its arguments (a constant)
        return _as_ball(jet, statement), sides
    natural = jet.value
    reduced = list(sides)
    for i, (g, (lo, hi)) in enumerate(zip(jet.grad, sides)):
        if hi > lo and g.is_finite():
            if g > 0:
                reduced[i] = (hi, hi)
            elif g < 0:
                reduced[i] = (lo, lo)
    reduced_t = tuple(reduced)
    if reduced_t != sides:
        return _bound_box(f, reduced_t, statement)
    centre = [0.5 * (lo + hi) for lo, hi in sides]
    fc = _as_ball(_call(f, [arb(c) for c in centre], statement), statement)
    mv = fc
    for g, b, c in zip(jet.grad, _balls(sides), centre):
        mv = mv + g * (b - c)
    enclosure = natural
    if mv.is_finite() and natural.is_finite():
        lo_b = arb.max(natural.lower(), mv.lower())
        hi_b = arb.min(natural.upper(), mv.upper())
        if not (lo_b > hi_b):
            enclosure = arb.union(lo_b, hi_b)
    elif mv.is_finite():
        enclosure = mv
    return enclosure, sides


def _violates(f: Callable, point: Sequence[float], statement: str) -> tuple[bool, str]:
    """Whether ``f(point) > 0`` for certain in ``CHECK_PREC``-bit ball arithmetic, and the ball as text."""
    old = ctx.prec
    ctx.prec = CHECK_PREC
    try:
        v = _as_ball(_call(f, [arb(x) for x in point], statement), statement)
        return bool(v.is_finite() and v > 0), v.str(30, radius=True)
    finally:
        ctx.prec = old


def certify(f: Callable[..., Any], box: Any, *, statement: str = "f(x) <= 0", max_boxes: int = 20_000,
            max_seconds: float = 10.0, min_width: float = 0.0) -> CertifyResult:
    """Prove ``f(x) <= 0`` for every ``x`` of a box, or find where it fails, by interval branch-and-bound.

    Parameters
    ----------
    f : callable
        ``f(x1, ..., xn)``, written with arithmetic operators and the functions of :data:`iv`; it is called
        with ``arb`` balls, jets and floats. Floats inside ``f`` are exact binary numbers; a printed decimal
        constant is ``iv.exact("0.2785")``.
    box : mapping name -> (lo, hi), or sequence of (lo, hi)
        The region; every side finite with ``lo <= hi`` (a named ``ParameterError`` otherwise).
    statement : str
        The statement in words, recorded in the result.
    max_boxes : int
        Budget: boxes processed at most, in [1, 2 000 000].
    max_seconds : float
        Budget: wall time at most [s], in (0, 600].
    min_width : float
        Sub-boxes whose every side is narrower than this are not split further (they count as unresolved);
        0 splits down to the floats.

    Returns
    -------
    CertifyResult
        ``proven``, ``counterexample`` (the first violating point the best-first search meets: the sub-box
        with the largest upper bound is split first, so a violation confined to a tiny sub-box is found),
        or ``undecided`` with the unresolved volume.

    Raises
    ------
    ParameterError
        A bad box or budget.
    CertifyError
        ``f`` does not evaluate on interval balls (it uses ``math`` or ``numpy``), or returns no number.

    Notes
    -----
    Each sub-box is bounded by the natural interval extension intersected with the mean-value form, after
    collapsing the sides along which ``f`` is monotone (the gradient is enclosed by forward-mode jets).
    A sub-box whose enclosure is NaN (``f`` cannot be evaluated there, e.g. ``sqrt`` of a negative part) is
    split like any other and, if it stays NaN, stays unresolved: never a silent "holds".
    """
    names, sides = _check_box(box)
    if isinstance(max_boxes, bool) or not isinstance(max_boxes, int) or not 1 <= max_boxes <= MAX_BOXES_CAP:
        raise ParameterError(f"certify: max_boxes must be an integer in [1, {MAX_BOXES_CAP}]; got {shown(max_boxes)}")
    if (isinstance(max_seconds, bool) or not isinstance(max_seconds, (int, float))
            or not 0 < max_seconds <= MAX_SECONDS_CAP):
        raise ParameterError(f"certify: max_seconds must be in (0, {MAX_SECONDS_CAP:g}] s; got {shown(max_seconds)}")
    if not isinstance(min_width, (int, float)) or not math.isfinite(min_width) or min_width < 0:
        raise ParameterError(f"certify: min_width must be a finite number >= 0; got {shown(min_width)}")
    method = ("interval branch-and-bound over python-flint arb balls at "
              f"{WORK_PREC} bits: natural extension intersected with the mean-value form, monotone sides collapsed "
              "by a jet (forward-mode) enclosure of the gradient; best-first splitting of the widest side; a "
              f"violating point re-evaluated at {CHECK_PREC} bits")
    total_volume = _volume(sides)
    scale = [max(hi - lo, 1e-300) for lo, hi in sides]
    start = time.perf_counter()
    old_prec = ctx.prec
    ctx.prec = WORK_PREC
    counter = itertools.count()
    heap: list[tuple[float, int, tuple[tuple[float, float], ...]]] = []
    stuck: list[tuple[float, tuple[tuple[float, float], ...], str]] = []  # unsplittable, undecided sub-boxes
    proved_upper = -math.inf
    boxes = 0
    nan_boxes = 0

    def result(status: str, **kw: Any) -> CertifyResult:
        return CertifyResult(status=status, statement=statement, names=names, box=sides, method=method, boxes=boxes,
                             seconds=time.perf_counter() - start, max_boxes=max_boxes,
                             max_seconds=float(max_seconds), **kw)

    try:
        heapq.heappush(heap, (-math.inf, next(counter), sides))
        while heap:
            if boxes >= max_boxes or time.perf_counter() - start > max_seconds:
                break
            _, _, cur = heapq.heappop(heap)
            boxes += 1
            enclosure, reduced = _bound_box(f, cur, statement)
            if enclosure.is_finite() and enclosure <= 0:
                # the enclosure's upper end is <= 0 for certain; its float may round above 0: 0 is then the bound
                proved_upper = max(proved_upper, min(_upper_float(enclosure), 0.0))
                continue
            # a candidate point: the centre of the reduced box (its corner when f is monotone)
            point = tuple(0.5 * (lo + hi) for lo, hi in reduced)
            bad, text = _violates(f, point, statement)
            if bad:
                return result("counterexample", failing_box=cur, point=point, value_at_point=text,
                              reason=f"f > 0 at the point, re-evaluated at {CHECK_PREC} bits")
            if not enclosure.is_finite():
                nan_boxes += 1
            widths = [hi - lo for lo, hi in cur]
            k = max(range(len(cur)), key=lambda i: widths[i] / scale[i])
            lo, hi = cur[k]
            mid = 0.5 * (lo + hi)
            if not (lo < mid < hi) or max(widths) < min_width:
                why = "f cannot be evaluated on it (NaN enclosure)" if not enclosure.is_finite() else \
                    "narrower than the resolution and its enclosure still straddles 0"
                stuck.append((_upper_float(enclosure) if enclosure.is_finite() else math.inf, cur, why))
                continue
            key = -_upper_float(enclosure) if enclosure.is_finite() else -math.inf
            for half in ((lo, mid), (mid, hi)):
                child = cur[:k] + (half,) + cur[k + 1:]
                heapq.heappush(heap, (key, next(counter), child))
    finally:
        ctx.prec = old_prec
    if not heap and not stuck:
        return result("proven", upper_bound=proved_upper,
                      reason=f"every one of the sub-boxes has an enclosure of f with upper end <= 0 ({boxes} boxes)")
    open_boxes = [b for _, _, b in heap] + [b for _, b, _ in stuck]
    vol = sum(_volume(b) for b in open_boxes)
    worst = stuck[0][1] if stuck and not heap else (heap[0][2] if heap else stuck[0][1])
    budget = ("the box budget" if boxes >= max_boxes else "the time budget") if heap else "the resolution"
    reason = (f"{budget} ran out with {len(open_boxes)} sub-boxes open"
              + (f"; f could not be evaluated (NaN) on {nan_boxes} sub-boxes" if nan_boxes else ""))
    return result("undecided", unresolved_volume=vol, unresolved_fraction=vol / total_volume if total_volume else 1.0,
                  failing_box=worst, reason=reason)


# ------------------------------------------------------------------------------------------------ interval Newton


@dataclass(frozen=True)
class RootEnclosure:
    """A rigorous enclosure of a root of a scalar function by interval Newton.

    ``lo <= root <= hi`` (decimal strings of the ``arb`` ball's ends, ``digits`` significant digits) when
    ``unique``: the Newton image of the interval fell inside it, which proves that it holds exactly one root.
    """

    statement: str
    start: tuple[float, float]
    ball: str
    lo: float
    hi: float
    radius: float
    unique: bool
    iterations: int
    precision_bits: int
    method: str

    @property
    def mid(self) -> float:
        return 0.5 * (self.lo + self.hi)

    def to_dict(self) -> dict[str, Any]:
        return {"statement": self.statement, "start": list(self.start), "ball": self.ball, "lo": self.lo,
                "hi": self.hi, "radius": self.radius, "existence_and_uniqueness_proven": self.unique,
                "iterations": self.iterations, "precision_bits": self.precision_bits, "method": self.method}


def enclose_root(f: Callable[[Any], Any], start: tuple[float, float], *, statement: str = "f(x) = 0",
                 precision_bits: int = 128, max_iter: int = 60) -> RootEnclosure:
    """Enclose the root of ``f`` in ``start`` by interval Newton ``N(X) = m - f(m) / f'(X)`` over ``arb`` balls.

    ``f`` is written with :data:`iv`; its derivative comes from jets. The iteration stops when the radius no
    longer shrinks; ``unique`` is True iff some Newton image was strictly inside the current interval (then
    the interval holds exactly one root, and every later interval still holds it).
    """
    lo, hi = (float(v) for v in start)
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise ParameterError(f"enclose_root: start must be a finite interval (lo, hi) with lo < hi; got {start!r}")
    if not isinstance(precision_bits, int) or not 53 <= precision_bits <= 4096:
        raise ParameterError(f"enclose_root: precision_bits must be an integer in [53, 4096]; got {shown(precision_bits)}")
    old = ctx.prec
    ctx.prec = precision_bits
    try:
        X = arb(lo).union(arb(hi))
        unique = False
        k = 0
        sign_lo = _as_ball(_call(f, [arb(lo)], statement), statement)
        for k in range(1, max_iter + 1):
            m = arb(X.mid())
            fm = _as_ball(_call(f, [m], statement), statement)
            d = _call(f, [Jet(X, (arb(1),))], statement)
            if not isinstance(d, Jet) or not d.grad[0].is_finite() or d.grad[0].contains(0):
                # the derivative's enclosure contains 0 (X too wide): bisect on the sign, then try Newton again
                if (fm > 0 and sign_lo < 0) or (fm < 0 and sign_lo > 0):
                    X = X.lower().union(m)
                elif (fm > 0 and sign_lo > 0) or (fm < 0 and sign_lo < 0):
                    X = m.union(X.upper())
                    sign_lo = fm
                else:
                    break
                continue
            N = m - fm / d.grad[0]
            if not N.overlaps(X):
                raise ParameterError(f"enclose_root: {statement}: no root in {start!r} (the Newton image "
                                     f"{N.str(10)} misses the interval)")
            if N.lower() > X.lower() and N.upper() < X.upper():
                unique = True
            new = N.intersection(X)
            if not (new.rad() < X.rad()):
                X = new
                break
            X = new
        return RootEnclosure(statement=statement, start=(lo, hi), ball=X.str(40, radius=True),
                             lo=float(X.lower().mid()), hi=float(X.upper().mid()), radius=float(X.rad()),
                             unique=unique, iterations=k, precision_bits=precision_bits,
                             method=f"interval Newton over arb balls at {precision_bits} bits, derivative by jets")
    finally:
        ctx.prec = old


# ------------------------------------------------------------------------------------------------ identities


@dataclass(frozen=True)
class IdentityResult:
    """What :func:`check_identity` established about ``lhs == rhs``.

    ``status`` is ``identical`` (the simplified difference is 0), ``different`` (``witness`` is a rational
    point where the difference, evaluated to 50 significant digits, is ``witness_value`` != 0) or
    ``undecided``; ``difference`` is the simplified ``lhs - rhs`` as text (``"0"`` when identical).
    """

    status: str
    statement: str
    difference: str
    method: str
    witness: dict[str, str] | None = None
    witness_value: str | None = None

    @property
    def identical(self) -> bool:
        return self.status == "identical"

    @property
    def grade(self) -> str:
        return {"identical": "proven", "different": "counterexample", "undecided": "searched"}[self.status]

    def to_dict(self) -> dict[str, Any]:
        return {"status": self.status, "statement": self.statement, "difference": self.difference,
                "method": self.method, "witness": self.witness, "witness_value": self.witness_value}


def _sympy_matrix(x: Any, what: str):
    import sympy as sp

    if isinstance(x, str):
        try:
            return sp.Matrix([sp.sympify(x)])
        except (sp.SympifyError, SyntaxError, TypeError) as exc:
            raise ParameterError(f"check_identity: {what} = {x!r} is not an expression sympy can read ({exc})") from None
    if isinstance(x, sp.MatrixBase):
        return sp.Matrix(x)
    if isinstance(x, (list, tuple)):
        return sp.Matrix(x)
    if isinstance(x, (sp.Basic, int, Fraction)) and not isinstance(x, bool):
        return sp.Matrix([sp.sympify(x)])
    raise ParameterError(f"check_identity: {what} must be a sympy expression, a matrix, a list or a string; "
                         f"got {shown(x)} of type {type(x).__name__}")


def _simplified(e):
    import sympy as sp

    e = sp.expand(e)
    if e == 0:
        return e
    for step in (sp.cancel, sp.together, sp.trigsimp, sp.simplify):
        e = step(e)
        if e == 0:
            return e
    return sp.expand(e)


def check_identity(lhs: Any, rhs: Any, *, statement: str = "lhs = rhs", seed: int = 0,
                   tries: int = 8) -> IdentityResult:
    """Whether ``lhs`` and ``rhs`` are identical as expressions (sympy), with a witness point when they are not.

    ``lhs``, ``rhs``: sympy expressions, matrices (elementwise) or strings sympy reads. The difference is
    put in a normal form (``cancel`` for a rational function, ``expand`` otherwise); 0 means ``identical``.
    Else up to ``tries`` rational points (small numerators and denominators,
    from ``seed``, positive for a symbol declared positive or non-negative) are tried and the difference
    evaluated there to 50 significant digits: a value whose magnitude exceeds 10^-40 makes them ``different``
    (the point is the counterexample). If none does, the difference is simplified (``cancel``, ``together``,
    ``trigsimp``, ``simplify``): 0 means ``identical``, anything else ``undecided``.
    """
    import random

    import sympy as sp

    L, R = _sympy_matrix(lhs, "lhs"), _sympy_matrix(rhs, "rhs")
    if L.shape != R.shape:
        raise ParameterError(f"check_identity: lhs and rhs must have the same shape; got {L.shape} and {R.shape}")
    method = "sympy: lhs - rhs expanded and simplified (cancel, together, trigsimp, simplify)"
    # a rational function is decided by cancel (a normal form); anything else is expanded first
    E = (L - R).applyfunc(lambda e: sp.cancel(e) if e.is_rational_function() else sp.expand(e))
    if all(e == 0 for e in E):
        return IdentityResult("identical", statement, "0", method)
    symbols = sorted(set().union(*(e.free_symbols for e in E)), key=str)
    rng = random.Random(seed)

    def witness(D):
        for _ in range(tries):
            # rational points inside each symbol's stated domain (a positive symbol gets a positive value)
            pt = {s: sp.Rational((abs(n) if (s.is_positive or s.is_nonnegative) else n), rng.randint(2, 7))
                  for s in symbols for n in [rng.randint(-9, 9) or 1]}
            for e in D:
                if e == 0:
                    continue
                try:
                    v = sp.N(e.subs(pt), 50)
                except (ValueError, TypeError, ZeroDivisionError):
                    continue
                if v.is_number and v.is_finite and abs(v) > sp.Float("1e-40"):
                    return pt, v
        return None

    # a witness first (cheap): simplify is only needed when the difference vanishes at the points tried
    found = witness(E)
    if found is not None:
        pt, v = found
        # the difference as the reader wants it: simplified when it is small, put over one denominator otherwise
        D = E.applyfunc(lambda e: sp.simplify(e) if sp.count_ops(e) < 80 else
                        (sp.cancel(sp.together(e)) if sp.count_ops(e) < 200 else e))
        return IdentityResult("different", statement, str(D[0] if D.shape == (1, 1) else D),
                              method + "; witness evaluated to 50 significant digits (sympy evalf)",
                              {str(k): str(val) for k, val in pt.items()}, str(sp.N(v, 20)))
    D = E.applyfunc(_simplified)
    if all(e == 0 for e in D):
        return IdentityResult("identical", statement, "0", method)
    return IdentityResult("undecided", statement, str(D[0] if D.shape == (1, 1) else D),
                          method + "; no rational witness found")


# ------------------------------------------------------------------------------------------------ exact PD


@dataclass(frozen=True)
class PositiveDefiniteResult:
    """Exact (rational) decision of ``M > 0`` for a symmetric matrix.

    ``positive_definite`` iff every pivot of the LDL^T factorisation without pivoting is > 0 (for a symmetric
    matrix, the leading principal minors are the products of the pivots: Sylvester's criterion). Otherwise
    ``witness`` is a rational vector ``v`` with ``v^T M v = witness_value <= 0`` exactly (< 0 when the pivot
    where the factorisation stopped is < 0, or is 0 with ``M v != 0``: a step along a coordinate then makes
    the value negative). ``least_pivot`` is the
    smallest pivot computed (as a float, and exactly as ``p/q`` text).
    """

    name: str
    n: int
    positive_definite: bool
    least_pivot: float
    least_pivot_exact: str
    failing_index: int | None = None
    witness: tuple[str, ...] | None = None
    witness_value: str | None = None
    #: the Rayleigh quotient v^T M v / v^T v of the witness: an exact upper bound on lambda_min(M)
    witness_rayleigh: str | None = None
    method: str = ("exact rational LDL^T (python-flint fmpq) without pivoting: all pivots > 0 iff the symmetric "
                   "matrix is positive definite (Sylvester)")

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "n": self.n, "positive_definite": self.positive_definite,
                "least_pivot": self.least_pivot, "least_pivot_exact": self.least_pivot_exact,
                "failing_index": self.failing_index, "witness": None if self.witness is None else list(self.witness),
                "witness_value": self.witness_value, "witness_rayleigh": self.witness_rayleigh,
                "method": self.method}


def _qfloat(q: fmpq) -> float:
    """The float nearest an exact rational (through a 53-bit ball; no overflow for long numerators)."""
    return float(arb(q).mid())


def _fraction_text(q: fmpq, limit: int = 60) -> str:
    s = str(q)
    return s if len(s) <= limit else f"{_qfloat(q):.17g} (exact fraction of {len(s)} characters)"


def check_positive_definite(M: Any, *, name: str = "M", exact: bool = False) -> PositiveDefiniteResult:
    """Decide ``M > 0`` exactly: ``M`` symmetric, entries floats (taken exactly) or rationals.

    ``exact=False`` (default) requires ``M`` symmetric as given (a float matrix symmetric to round-off is
    refused: symmetrise it first, exactly, e.g. ``(M + M.T) / 2`` in rationals); the decision is about the
    matrix exactly as given, entry by entry.
    """
    rows = [list(r) for r in M]
    n = len(rows)
    if n == 0 or any(len(r) != n for r in rows):
        raise ParameterError(f"check_positive_definite: {name} must be a non-empty square matrix; got {shown(M)}")
    A = [[to_fmpq(x) for x in r] for r in rows]
    for i in range(n):
        for j in range(i + 1, n):
            if A[i][j] != A[j][i]:
                raise ParameterError(f"check_positive_definite: {name} must be exactly symmetric; entry "
                                     f"({i}, {j}) = {A[i][j]} differs from ({j}, {i}) = {A[j][i]}")
    decision = ldl_exact(A)  # the exact LDL^T (kkv_analysis.linear.exact)
    least = min(decision.pivots)
    if not decision.positive_definite:
        v, quad = decision.witness, decision.quad
        return PositiveDefiniteResult(name, n, False, _qfloat(least), _fraction_text(least),
                                      failing_index=decision.failing_index,
                                      witness=tuple(_fraction_text(x) for x in v), witness_value=_fraction_text(quad),
                                      witness_rayleigh=_fraction_text(quad / sum((x * x for x in v), fmpq(0))))
    return PositiveDefiniteResult(name, n, True, _qfloat(least), _fraction_text(least))


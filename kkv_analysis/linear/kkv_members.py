"""Verified destabilising members of the KKV loop: each one's own nonlinear loop re-trimmed and re-linearised.

A proven lower bound on the stability margin (the box scaled by ``k`` about
its nominal) says which members are stable; the upper bound is a *member*:
a parameter vector at scale ``k_u`` whose loop is unstable. For the KKV loop
the member is verified on its own model, never on the LFT that stands for the
family: :func:`verify_member` builds the member's scenario, trims its
nonlinear closed loop and linearises it there
(:func:`~.kkv_uncertain.member_linearisation`), and reads the largest real
part of its poles.

:func:`destabilising_member` searches for the smallest such scale, the
classical route of a real-mu lower bound by vertex directions (the worst
real perturbation of an eigenvalue crossing is at a vertex of the box to first
order, Packard and Doyle, "The complex structured singular value", 1993,
sec. 9): along a direction ``d`` of signs, the scale ``k`` is bisected between
a verified stable and a verified unstable member (each bisection step one
re-trimmed member); at the crossing the direction is renewed with the signs of
the sensitivity of the critical eigenvalue ``lambda`` to each normalised
parameter, ``d lambda / d delta_i = Re(w^H A_i v) / (w^H v) * dp_i/d delta_i``
(``v``, ``w``: right and left eigenvectors of the member's ``A``, ``A_i``:
the family's term, :class:`~.kkv_uncertain.ParametricModel`). The direction
may also start from a given member (the mixed-mu lower bound's destabilising
perturbation, :func:`kkv_analysis.linear.robust_stability`). The search stops
when the signs repeat or after ``iterations`` directions; its answer is the
smallest verified unstable scale (grade ``counterexample`` for the statement
"every member up to that scale is stable"; the search itself can miss a
smaller one, which the proven lower bound brackets).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.linalg as sl

from ..errors import ParameterError
from ..scenario import Scenario
from .kkv_uncertain import ParameterRange, ParametricModel, member_linearisation, scaled_value
from .trim import TrimError

__all__ = ["MemberCheck", "SearchOutcome", "verify_member", "destabilising_member", "critical_pole", "eigenvalue_sensitivity"]


def critical_pole(A: np.ndarray) -> complex:
    """The pole of largest real part (upper half plane of a pair)."""
    lam = np.linalg.eigvals(A)
    top = lam[np.argmax(lam.real)]
    return complex(top.real, abs(top.imag))


@dataclass(frozen=True)
class MemberCheck:
    """A member re-trimmed and re-linearised: its values and the pole of largest real part.

    Attributes
    ----------
    scale : float
        ``max_i |delta_i|``: the member lies on the boundary of the box scaled by this.
    deltas, values : dict
        Normalised coordinates and physical values of the parameters that differ from nominal.
    max_real_pole : float
        Largest real part of the poles of its own linearised closed loop [1/s] (NaN: no trim).
    frequency : float
        ``|imag|`` of that pole [rad/s].
    diagnosis : str
        Why there is no pole (the trim error), else ``""``.
    """

    scale: float
    deltas: dict[str, float]
    values: dict[str, float]
    max_real_pole: float
    frequency: float
    diagnosis: str = ""

    @property
    def unstable(self) -> bool:
        return math.isfinite(self.max_real_pole) and self.max_real_pole > 0.0

    @property
    def stable(self) -> bool:
        return math.isfinite(self.max_real_pole) and self.max_real_pole < 0.0


def verify_member(model: ParametricModel, base: Scenario, deltas: Mapping[str, float], *,
                  value_of: Callable[[ParameterRange, float], float] = scaled_value) -> MemberCheck:
    """Re-trim and re-linearise the member at normalised ``deltas`` (names of ``model.parameters``).

    ``value_of(p, delta)`` maps a normalised coordinate to the physical value (default
    :func:`~.kkv_uncertain.scaled_value`; pass the LFT's own normalisation to check its members).
    """
    by = {p.name: p for p in model.parameters}
    unknown = sorted(set(deltas) - set(by))
    if unknown:
        raise ParameterError(f"verify_member: parameter {unknown[0]!r} is not one of the family's {sorted(by)}")
    return _verified(model, base, deltas, value_of, {})


def _linearised(model: ParametricModel, base: Scenario, values: Mapping[str, float], memo: dict) -> np.ndarray:
    """The member's re-trimmed, re-linearised ``A`` (:func:`~.kkv_uncertain.member_linearisation`), computed
    once per member in ``memo`` (the search asks for a member's ``A`` again for its sensitivities)."""
    key = tuple(sorted(values.items()))
    if key not in memo:
        memo[key] = member_linearisation(base, values, reference_deg=model.reference_deg,
                                         disturbance=model.disturbance, loops=False).A
    return memo[key]


def _verified(model: ParametricModel, base: Scenario, deltas: Mapping[str, float],
              value_of: Callable[[ParameterRange, float], float], memo: dict) -> MemberCheck:
    """:func:`verify_member` with the members' ``A`` kept in ``memo`` (:func:`_linearised`)."""
    by = {p.name: p for p in model.parameters}
    d = {n: float(v) for n, v in deltas.items() if float(v) != 0.0}
    values = {n: float(value_of(by[n], v)) for n, v in d.items()}
    scale = max((abs(v) for v in d.values()), default=0.0)
    try:
        A = _linearised(model, base, values, memo)
    except TrimError as exc:
        return MemberCheck(scale, d, values, math.nan, math.nan, f"TrimError: {exc}")
    except ParameterError as exc:  # a value outside its parameter's domain: no member of the vehicle
        return MemberCheck(scale, d, values, math.nan, math.nan, f"not a member: {exc}")
    pole = critical_pole(A)
    return MemberCheck(scale, d, values, pole.real, pole.imag)


@dataclass(frozen=True)
class SearchOutcome:
    """The smallest verified destabilising member found, and the stable one beside it.

    ``member`` is None when no member up to ``max_scale`` was unstable; ``stable_below`` is the member at
    the largest scale verified stable along the final direction (the bisection's other end).
    """

    member: MemberCheck | None
    stable_below: MemberCheck | None
    directions: int
    evaluations: int
    max_scale: float
    history: list[dict[str, Any]] = field(default_factory=list)


def eigenvalue_sensitivity(model: ParametricModel, A: np.ndarray, deltas: Mapping[str, float],
                           value_of: Callable[[ParameterRange, float], float] = scaled_value) -> dict[str, float]:
    """``d Re(lambda) / d delta_i`` of the critical eigenvalue of ``A`` (module docstring)."""
    lam, left, right = sl.eig(A, left=True, right=True)
    i = int(np.argmax(lam.real))
    v, w = right[:, i], left[:, i]
    den = w.conj() @ v
    out = {}
    for p in model.parameters:
        d0 = float(deltas.get(p.name, 0.0))
        h = 1e-6
        dp = (value_of(p, d0 + h) - value_of(p, d0 - h)) / (2 * h)
        out[p.name] = float(((w.conj() @ model.A_terms[p.name] @ v) / den).real * dp)
    return out


def destabilising_member(
    model: ParametricModel, base: Scenario, *, start: Mapping[str, float] | None = None,
    value_of: Callable[[ParameterRange, float], float] = scaled_value, max_scale: float = 4.0,
    iterations: int = 6, bisections: int = 12,
) -> SearchOutcome:
    """Search for the smallest scale with a verified unstable member (module docstring).

    Parameters
    ----------
    model : ParametricModel
        The family (its terms give the sensitivities; the members are the nonlinear loop's).
    base : Scenario
        The nominal scenario the members are built from.
    start : mapping, optional
        Normalised coordinates of a member whose signs give the first direction (e.g. the mixed-mu lower
        bound's destabilising perturbation); default the sensitivity signs at the nominal.
    max_scale : float
        Largest scale searched (the box's bounds must stay inside the parameters' domains there:
        ``value_of`` of a positive parameter at ``-max_scale`` must be valid, else that member is not one).
    iterations, bisections : int
        Directions tried, and bisection steps per direction.
    """
    if not (isinstance(max_scale, (int, float)) and not isinstance(max_scale, bool) and math.isfinite(max_scale)
            and max_scale > 0):
        raise ParameterError(f"destabilising_member: max_scale must be a finite number > 0; got {max_scale!r}")
    for k, v in (("iterations", iterations), ("bisections", bisections)):
        if not isinstance(v, int) or isinstance(v, bool) or v < 1:
            raise ParameterError(f"destabilising_member: {k} must be an integer >= 1; got {v!r}")
    names = [p.name for p in model.parameters]
    evals = 0
    if start:
        signs = {n: (1.0 if float(start.get(n, 0.0)) >= 0 else -1.0) for n in names}
    else:
        signs = {n: (1.0 if s >= 0 else -1.0) for n, s in eigenvalue_sensitivity(model, model.A0, {}, value_of).items()}
    best: MemberCheck | None = None
    best_stable: MemberCheck | None = None
    history: list[dict[str, Any]] = []
    seen: list[dict[str, float]] = []
    memo: dict = {}
    hi = max_scale
    for it in range(iterations):
        if signs in seen:
            break
        seen.append(dict(signs))
        # bracket: the top of this direction must be unstable, below the best scale found so far
        top_scale = min(hi, best.scale if best is not None else max_scale)
        top = _verified(model, base, {n: top_scale * s for n, s in signs.items()}, value_of, memo)
        evals += 1
        while not math.isfinite(top.max_real_pole) and top.diagnosis.startswith("not a member") and top_scale > 1e-3:
            top_scale *= 0.8  # past a parameter's domain along this direction: the largest valid scale below
            top = _verified(model, base, {n: top_scale * s for n, s in signs.items()}, value_of, memo)
            evals += 1
        if not top.unstable:
            history.append({"direction": it, "scale": top_scale, "max_real_pole": top.max_real_pole,
                            "crossing": None})
            if not math.isfinite(top.max_real_pole):
                break
            # stable at the top of this direction: renew the signs where the critical pole is, at that member
            signs = _next_signs(model, base, top, value_of, signs, memo)
            evals += 1
            continue
        lo_s, lo_m, hi_s, hi_m = 0.0, None, top_scale, top
        for _ in range(bisections):
            mid = 0.5 * (lo_s + hi_s)
            m = _verified(model, base, {n: mid * s for n, s in signs.items()}, value_of, memo)
            evals += 1
            if m.unstable:
                hi_s, hi_m = mid, m
            elif m.stable:
                lo_s, lo_m = mid, m
            else:  # no trim or a pole on the axis: not a verified member on either side; shrink from above
                hi_s = mid
        history.append({"direction": it, "scale": hi_m.scale, "max_real_pole": hi_m.max_real_pole,
                        "frequency": hi_m.frequency, "crossing": [lo_s, hi_m.scale]})
        if best is None or hi_m.scale < best.scale:
            best, best_stable = hi_m, lo_m
        signs = _next_signs(model, base, hi_m, value_of, signs, memo)
        evals += 1
    return SearchOutcome(best, best_stable, len(seen), evals, float(max_scale), history)


def _next_signs(model, base, member: MemberCheck, value_of, signs, memo: dict) -> dict[str, float]:
    """The sensitivity signs at ``member`` (its own re-linearised ``A``, from ``memo`` when the search has it),
    a zero sensitivity keeping its sign."""
    sens = eigenvalue_sensitivity(model, _linearised(model, base, member.values, memo), member.deltas, value_of)
    return {n: (signs[n] if sens[n] == 0 else (1.0 if sens[n] > 0 else -1.0)) for n in signs}

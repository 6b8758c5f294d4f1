"""The KKV loop's linearisation over an uncertainty box, as an affine family plus an entrywise remainder.

The Monte Carlo box (``studies/monte_carlo.toml``, ``[distributions]``) acts on
the linearised closed loop of Ning, Liu, Wang and Luo (2023) through two routes:

* **explicitly, through the plant's equations (1), (8)** at a trim that does
  not move: ``xi' = (G(xi) + Delta G) omega`` and ``omega' = ... + A_h omega +
  B_h sin(xi) + c_eta eta (xi + omega)``, ``eta' = -a_eta eta + b_xi theta psi
  gamma + ...``. The trim has ``xi = xi_d`` and ``omega = 0`` whatever the
  parameters (:mod:`.trim`, "Structure of the equilibrium"), so ``Delta G``
  and ``A_h`` (they multiply ``omega``) never move it: the Jacobian is affine
  in them, exactly (``d xi'/d omega = G + Delta G``, ``d omega'/d omega =
  A_h + ...``). So is it in ``B_h[i][j]`` when ``sin(xi_d[j]) = 0`` (its only
  other appearance, in the acceleration the actuator must supply, vanishes),
  and in ``a_eta`` and ``c_eta`` when the trim's ``eta* = b_xi theta psi
  gamma / a_eta`` is 0 (a reference with a zero angle, as the nominal one's
  roll): ``d eta'/d eta = -a_eta`` and ``d omega'/d eta = c_eta xi_d``.
  These are the **exact** parameters (:func:`classify`).
* **through the trim**: every other entry of the box (the inertia scale, the
  disturbance scale, ``B_h`` where ``sin(xi_d) != 0``, ``a_eta`` and ``c_eta``
  where ``eta* != 0``, and any entry this module does not know) changes the
  acceleration ``g(u*)`` the actuator must supply at rest, hence ``u*``, the
  observer's ``d_hat*``, the controller's filters and adaptive states at the
  trim, and so the Jacobian of the law (61) (which divides by ``dg/du(u*)``)
  and of the plant (``d omega'/du = dg/du(u*) / inertia_scale``): not
  affinely. These are the **trim-coupled** parameters.

Entries of the box that the linearisation does not depend on at all
(:data:`NO_EFFECT`) are left out, each with its reason: the initial state
(the trim starts at rest at the reference), and the time-varying parts that
:func:`~.trim.trim_scenario` freezes (the sine of ``d0``: amplitude 0, so its
phase and frequency do nothing; ``c_xi = 0``).

The family (:func:`parametric_model`)
-------------------------------------
For each kept parameter ``p_i`` (nominal ``p0_i``, range ``[lo_i, hi_i]``)
the term ``M_i`` of each matrix ``M`` (the closed loop's ``A``; ``A, B, C, D``
of the plant ``P`` and of the controller side ``K``, :mod:`.loops`) is the
secant over the whole range, ``M_i = (M(hi_i) - M(lo_i)) / (hi_i - lo_i)``
with the other parameters nominal, each member re-trimmed and re-linearised
(:func:`member_linearisation`). For an exact parameter the secant is the
derivative (no remainder along it); for a trim-coupled one it is the chord,
whose largest deviation over the range is about half the tangent's. The
affine part is ``M(p) ~ M0 + sum_i (p_i - p0_i) M_i`` with ``M0`` the nominal
matrix (so the nominal member is exact).

The remainder ``R >= 0`` is the entrywise bound on ``|M(p) - affine(p)|``
over the box. It is zero for a family of exact parameters (up to the
linearisation's own differencing error, which :attr:`ParametricModel.affinity_defect`
measures at the nominal point: the secant through the ends must pass through
``M0``). With trim-coupled parameters it is **measured, not proven**: the
largest deviation over every vertex of the trim-coupled sub-box (all of them
up to :data:`MAX_ENUMERATED_VERTICES`, else a seeded random subset) and a
seeded set of interior points, the exact parameters held nominal (the
remainder does not depend on them: they enter only the plant's rows, affinely
and without products with the trim-coupled ones; ``tests/test_kkv_uncertain.py``
checks it). :attr:`ParametricModel.remainder_growth` says how much the bound
grew over the second half of the samples: a bound still growing is not yet
the supremum.

The whole box (:func:`whole_box_family`)
----------------------------------------
The trim-coupled parameters act on the loop through ``u*`` and the inertia
scale, and they do so in a structured way that a change of state coordinates
removes. The law (61) divides by ``g'(u*)`` (its command states' rows scale
by ``1 / g'(u_k*)``), and the plant's ``d omega_k'/d u_k = g'(u_k*) /
inertia_scale_k`` (8). So in the coordinates ``x~ = T x``, ``T = diag(1, ...,
s_k, ...)``, ``s_k = g'(u_k*) / g'(u0_k*)`` on the command states
``controller_u[k]`` (:func:`input_scaled`; a similarity per member, so the
same eigenvalues, and for each member its own ``u*``), the two cancel: what is
left depends on the disturbance scale not at all and on ``B_h`` and
``1 / inertia_scale`` affinely (measured at the nominal point: the remainder
after the secant terms fell from 5.2e3 in the original coordinates to 2.5e-5,
the size of the finite-difference Jacobian's own error). Every parameter is
then a real scalar of the LFT: the exact ones as before (``T`` leaves their
terms alone), the trim-coupled ones with their input-scaled secants in the
coordinate :func:`coordinate` (the inertia scales as their reciprocals,
:func:`coordinate_ureal`), and the remainder is one complex block, measured on
a design of its own over every parameter (:attr:`ParametricModel.S_remainder`).
It is this, not the chain rule ``dA/dp = dJ/dp + dJ/dx dx*/dp`` of the trim,
that gives the trim-coupled parameters as real parameters: a tangent at the
nominal leaves the curvature in ``g'(u*)`` (about 4 % of the law's gain over
the disturbance scale's range) in the remainder, which the nominal loop
tolerates only up to a norm of 7e-3 on that support; the input scaling removes
the curvature. Where ``eta* != 0`` (a rolled reference) ``a_eta`` and
``c_eta`` enter through ``c_eta eta* = c_eta b theta psi gamma / a_eta``, a
product the scaling does not remove: there the remainder stays large.

Evidence grades (:mod:`kkv_analysis.evidence`): the family contains the
linearised KKV loop of every member of the box *exactly* for the exact
parameters (grade ``bounded``: the proof rests on the finite-difference
Jacobian of :func:`~.trim.linearize`), and only on the sampled remainder for
the trim-coupled ones (grade ``sampled``). :attr:`ParametricModel.coverage_grade`
is the weakest of the two that apply; the whole box's family
(:func:`whole_box_family`) too rests on a sampled remainder (grade
``sampled``). A sound enclosure of that remainder (interval arithmetic through
the trim and the blocks' Jacobians) is not built here.
"""

from __future__ import annotations

import dataclasses
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import control as ct
import numpy as np

from ..closed_loop import ClosedLoop, build_closed_loop, structure_of
from ..errors import ParameterError
from ..evidence import weakest
from ..parameters import replace_path, shown
from ..scenario import Scenario
from .jacobian import BlockMemo
from .loops import plant_and_controller
from .uncertain import UReal
from .trim import DISTURBANCE_MODES, LINEARIZE_EPS, Trim, linearize_closed_loop, trim_closed_loop, trim_scenario

__all__ = [
    "NO_EFFECT",
    "MAX_ENUMERATED_VERTICES",
    "ParameterRange",
    "MemberLinearisation",
    "ParametricModel",
    "classify",
    "apply_values",
    "member_scenario",
    "member_linearisation",
    "parametric_model",
    "scaled_value",
    "kept_states",
    "closed_loop_family",
    "whole_box_family",
    "whole_box_coverage",
    "WHOLE_BOX_MIN_SCALE",
    "physical_values",
    "input_scaled",
    "input_scaled_remainder",
    "coordinate",
    "coordinate_ureal",
    "RECIPROCAL",
    "TERM_RTOL",
    "loop_families",
    "SUPPORT_RTOL",
    "block_tolerance",
    "small_gain_tolerance",
]

#: Box entries the linearisation at a trim does not depend on, path prefix -> why (module docstring).
NO_EFFECT: dict[str, str] = {
    "initial.": "the trim starts at rest at the reference (trim_scenario replaces the initial state), so neither "
                "the operating point nor its Jacobian depends on it",
    "plant.disturbance_phase": "trim_scenario sets the sine amplitude of d0 to 0: its phase has no effect",
    "plant.disturbance_amplitude": "trim_scenario sets the sine amplitude of d0 to 0",
    "plant.disturbance_frequency": "trim_scenario sets the sine amplitude of d0 to 0: its frequency has no effect",
    "plant.chi_xi_gain": "trim_scenario sets c_xi = 0 (the time-varying term c_xi xi sin(w_chi t) of chi)",
    "plant.chi_frequency": "trim_scenario sets c_xi = 0, so the frequency of that term has no effect",
}

#: Up to this many vertices of the trim-coupled sub-box are all evaluated for the remainder; beyond, a
#: seeded random subset of ``vertices`` of them.
MAX_ENUMERATED_VERTICES = 256

_ELEMENT = re.compile(r"^(?P<path>[A-Za-z_][\w.]*?)(?P<index>(\[\d+\])*)$")


@dataclass(frozen=True)
class ParameterRange:
    """One uncertain scalar of the box: an element of a scenario field, its nominal value and range.

    Attributes
    ----------
    name : str
        The element's name as the Monte Carlo box names it: the dotted scenario path, then one
        ``[k]`` per axis (``"plant.delta_G[0][1]"``, ``"plant.disturbance_scale"``).
    nominal, lo, hi : float
        Physical values, ``lo <= nominal <= hi``, ``lo < hi``.
    unit : str
    """

    name: str
    nominal: float
    lo: float
    hi: float
    unit: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not _ELEMENT.match(self.name):
            raise ParameterError(f"ParameterRange.name must be a dotted scenario path with optional [k] indices; "
                                 f"got {shown(self.name)}")
        for k in ("nominal", "lo", "hi"):
            v = getattr(self, k)
            if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v):
                raise ParameterError(f"{self.name}: {k} must be a finite number; got {shown(v)}")
            object.__setattr__(self, k, float(v))
        if not self.lo < self.hi:
            raise ParameterError(f"{self.name}: the range [lo, hi] = [{self.lo:g}, {self.hi:g}] is empty or "
                                 f"inverted (need lo < hi)")
        if not self.lo <= self.nominal <= self.hi:
            raise ParameterError(f"{self.name}: nominal = {self.nominal:g} lies outside its range "
                                 f"[{self.lo:g}, {self.hi:g}]")

    @property
    def ureal(self) -> UReal:
        """The parameter as the LFT's :class:`~kkv_analysis.linear.uncertain.UReal` (needs ``lo < nominal < hi``)."""
        return UReal(self.name, self.nominal, self.lo, self.hi)

    @property
    def path(self) -> str:
        """The scenario field (``"plant.delta_G"``)."""
        return _ELEMENT.match(self.name)["path"]

    @property
    def index(self) -> tuple[int, ...]:
        """The element's index in the field (``(0, 1)``; ``()`` for a scalar field)."""
        return tuple(int(k) for k in re.findall(r"\[(\d+)\]", self.name))


def scaled_value(p: ParameterRange, delta: float) -> float:
    """The physical value at normalised coordinate ``delta``: the LFT's own normalisation
    (:meth:`kkv_analysis.linear.uncertain.UReal.value`, MATLAB's bilinear map for an asymmetric range), so
    that a scale ``k`` means the same box (``|delta| <= k``) for the lower bound and for a verified member."""
    return p.ureal.value(float(delta))


# --------------------------------------------------------------------------- members


def _angle_product_zero(reference_deg: Sequence[float]) -> bool:
    return any(float(a) == 0.0 for a in reference_deg)


def classify(name: str, reference_deg: Sequence[float]) -> str:
    """``"no_effect"``, ``"exact"`` or ``"trim_coupled"``: how the linearisation at ``reference_deg`` depends on
    box entry ``name`` (module docstring; an entry this module does not know is ``"trim_coupled"``: its
    dependence is then measured, never assumed)."""
    for prefix in NO_EFFECT:
        if name.startswith(prefix):
            return "no_effect"
    path = _ELEMENT.match(name)["path"] if _ELEMENT.match(name) else name
    if path in ("plant.delta_G", "plant.delta_h_omega"):
        return "exact"
    if path == "plant.delta_h_xi":
        j = int(re.findall(r"\[(\d+)\]", name)[-1])
        return "exact" if math.sin(math.radians(float(reference_deg[j]))) == 0.0 else "trim_coupled"
    if path in ("plant.eta_decay", "plant.chi_eta_gain"):
        return "exact" if _angle_product_zero(reference_deg) else "trim_coupled"
    return "trim_coupled"


def apply_values(scenario: Scenario, values: Mapping[str, float]) -> Scenario:
    """``scenario`` with the elements named in ``values`` set (names as :attr:`ParameterRange.name`).

    Raises
    ------
    ParameterError
        A name that is no element of the scenario (the message names it and the field's shape), or a value
        outside its parameter's domain (the scenario's own validation, naming the parameter).
    """
    by_path: dict[str, list[tuple[tuple[int, ...], float]]] = {}
    for name, v in values.items():
        m = _ELEMENT.match(name) if isinstance(name, str) else None
        if m is None:
            raise ParameterError(f"apply_values: parameter name {shown(name)} is not a dotted scenario path "
                                 f"with optional [k] indices")
        by_path.setdefault(m["path"], []).append((tuple(int(k) for k in re.findall(r"\[(\d+)\]", name)), float(v)))
    out = scenario
    for path, items in by_path.items():
        obj: Any = out
        for part in path.split("."):
            if not dataclasses.is_dataclass(obj) or part not in {f.name for f in dataclasses.fields(obj)}:
                raise ParameterError(f"apply_values: the scenario has no parameter '{path}' (no field "
                                     f"'{part}' there)")
            obj = getattr(obj, part)
        arr = np.array(obj, dtype=float)
        for idx, v in items:
            if len(idx) != arr.ndim or any(not 0 <= k < n for k, n in zip(idx, arr.shape)):
                raise ParameterError(f"apply_values: '{path}{''.join(f'[{k}]' for k in idx)}' is no element of "
                                     f"'{path}' (shape {arr.shape})")
            arr[idx] = v
        value = float(arr) if arr.ndim == 0 else arr.tolist()
        try:
            out = replace_path(out, path, value if arr.ndim == 0 else _tuples(value))
        except (ParameterError, ValueError) as exc:
            raise ParameterError(f"apply_values: {exc}") from None
    return out


def _tuples(v):
    return tuple(_tuples(x) for x in v) if isinstance(v, list) else v


def member_scenario(base: Scenario, values: Mapping[str, float], *, reference_deg: Sequence[float],
                    disturbance: str = "constant") -> Scenario:
    """The trim scenario (:func:`~.trim.trim_scenario`) of the member of ``base`` with ``values`` set."""
    return trim_scenario(apply_values(base, values), reference_deg=reference_deg, disturbance=disturbance)


@dataclass
class MemberLinearisation:
    """One member re-trimmed and re-linearised: its trim, closed-loop ``A``, and ``P``, ``K`` (:mod:`.loops`)."""

    scenario: Scenario
    trim: Trim
    A: np.ndarray
    P: ct.StateSpace
    K: ct.StateSpace

    def poles(self) -> np.ndarray:
        return np.linalg.eigvals(self.A)


_LOOPS: dict[tuple, ClosedLoop] = {}


def _loop_for(scenario: Scenario) -> ClosedLoop:
    key = structure_of(scenario)
    if key not in _LOOPS:
        _LOOPS[key] = build_closed_loop(scenario)
    return _LOOPS[key]


def member_linearisation(base: Scenario, values: Mapping[str, float], *, reference_deg: Sequence[float],
                         disturbance: str = "constant", trim_tol: float = 1e-9, eps: float = LINEARIZE_EPS,
                         loops: bool = True, x0: np.ndarray | None = None) -> MemberLinearisation:
    """Trim and linearise the member of ``base`` with ``values``: its own nonlinear loop, not a model of it.

    The closed loop's ``A`` (:func:`~.trim.linearize_closed_loop`) and, with ``loops``, ``P`` and ``K``
    (:func:`~.loops.plant_and_controller`) from the same block evaluations. ``x0``: the trim's start value
    (default the plant trim's warmed start, :func:`~.trim.trim_closed_loop`; a neighbour's trim is closer).
    Raises :class:`~.trim.TrimError` when the member has no operating point.
    """
    sc = member_scenario(base, values, reference_deg=reference_deg, disturbance=disturbance)
    loop = _loop_for(sc)
    trim = trim_closed_loop(sc, tol=trim_tol, loop=loop, x0=x0)
    memo = BlockMemo()
    A = np.asarray(linearize_closed_loop(sc, trim, eps=eps, loop=loop, memo=memo).A)
    if loops:
        P, K = plant_and_controller(sc, trim, eps=eps, loop=loop, memo=memo)
    else:
        P = K = None
    return MemberLinearisation(sc, trim, A, P, K)


# --------------------------------------------------------------------------- the family


_MATS = ("A", "B", "C", "D")


def _mats(sys: ct.StateSpace) -> tuple[np.ndarray, ...]:
    return tuple(np.asarray(getattr(sys, k), dtype=float) for k in _MATS)


@dataclass(frozen=True)
class ParametricModel:
    """The linearised KKV loop at one operating point as an affine family plus an entrywise remainder.

    Attributes
    ----------
    reference_deg : tuple of 3 floats
        The trim attitude [pitch, yaw, roll] [deg].
    disturbance : str
        How d0 is frozen at the trim (:func:`~.trim.trim_scenario`).
    parameters : tuple of ParameterRange
        The kept parameters (those the linearisation depends on), in box order.
    kinds : dict
        Name -> ``"exact"`` or ``"trim_coupled"`` (:func:`classify`).
    left_out : dict
        Name -> why the linearisation does not depend on it (:data:`NO_EFFECT`).
    state_names : list of str
    A0 : ndarray
        The nominal closed loop's ``A`` (n x n).
    A_terms : dict
        Name -> ``A_i`` (module docstring: the secant over the range).
    A_remainder : ndarray
        Entrywise bound ``R >= 0`` on ``|A(p) - A0 - sum (p_i - p0_i) A_i|`` (measured; module docstring).
    P0, K0 : control.StateSpace
        The nominal plant and controller side (:func:`~.loops.plant_and_controller`).
    P_terms, K_terms : dict
        Name -> ``(A_i, B_i, C_i, D_i)`` of ``P`` and of ``K``.
    P_remainder, K_remainder : dict
        ``"A"``, ``"B"``, ``"C"``, ``"D"`` -> entrywise remainder bound of ``P`` and of ``K``.
    A_coupled, P_coupled, K_coupled
        Entrywise bounds on the whole deviation from the nominal caused by the trim-coupled parameters,
        ``|M(p) - M0|`` with the exact parameters nominal (measured on the same members as the remainder):
        what a complex block must cover when the trim-coupled parameters are not real scalars of the LFT
        (:func:`closed_loop_family`).
    affinity_defect : float
        Largest ``|M0 - secant line at p0|`` over the exact parameters' terms and every matrix: zero for an
        exactly affine dependence, up to the linearisation's differencing error; NaN when not measured (the
        terms from the plant block, :func:`parametric_model`'s ``check_affinity``).
    remainder_samples : int
        Members evaluated for the remainder (0 without trim-coupled parameters).
    remainder_vertices : int
        Of those, vertices of the trim-coupled sub-box.
    remainder_growth : float
        ``max(R_all) / max(R_first_half) - 1`` over the closed loop's entries (0: the second half of the
        samples did not raise the bound anywhere).
    nominal_max_real_pole : float
        Largest real part of the nominal closed loop's poles [1/s].
    nominal_u : tuple of float
        The nominal trim's command ``u0*``.
    input_states : tuple of int
        Indices of the law's command states ``controller_u[k]`` (empty for a loop without them: then the
        input-scaled family, :func:`whole_box_family`, is not available).
    S_terms : dict
        Trim-coupled name -> its secant term of the input-scaled matrix ``A~(p) = T(p) A(p) T(p)^-1``
        (:func:`input_scaled`), in the parameter's coordinate (:func:`coordinate`: the physical value, or its
        reciprocal for :data:`RECIPROCAL` entries).
    S_remainder : ndarray or None
        Entrywise bound on ``|A~(p) - A0 - sum_i (c_i(p) - c_i0) S_i|`` over the whole box (every parameter
        moved, the exact ones by their terms, which ``T`` leaves unchanged), measured on a design of its own:
        ``vertices`` seeded random vertices and ``interior`` interior points of the box of every kept
        parameter, re-trimmed and re-linearised (:func:`parametric_model`); None without trim-coupled
        parameters or input states.
    S_remainder_growth : float
        As ``remainder_growth``, for ``S_remainder``.
    S_samples : tuple of 2 int
        The members ``S_remainder`` was measured on: ``(all, vertices)``.
    """

    reference_deg: tuple[float, float, float]
    disturbance: str
    parameters: tuple[ParameterRange, ...]
    kinds: dict[str, str]
    left_out: dict[str, str]
    state_names: list[str]
    A0: np.ndarray
    A_terms: dict[str, np.ndarray]
    A_remainder: np.ndarray
    P0: Any
    K0: Any
    P_terms: dict[str, tuple[np.ndarray, ...]]
    K_terms: dict[str, tuple[np.ndarray, ...]]
    P_remainder: dict[str, np.ndarray]
    K_remainder: dict[str, np.ndarray]
    A_coupled: np.ndarray
    P_coupled: dict[str, np.ndarray]
    K_coupled: dict[str, np.ndarray]
    affinity_defect: float
    remainder_samples: int
    remainder_vertices: int
    remainder_growth: float
    nominal_max_real_pole: float
    evaluations: int = 0
    elapsed_s: float = field(default=0.0, compare=False)
    input_states: tuple[int, ...] = ()
    nominal_u: tuple[float, ...] = ()
    S_terms: dict[str, np.ndarray] = field(default_factory=dict)
    S_remainder: np.ndarray | None = None
    S_remainder_growth: float = math.nan
    S_samples: tuple[int, int] = (0, 0)

    @property
    def names(self) -> list[str]:
        return [p.name for p in self.parameters]

    @property
    def exact(self) -> list[str]:
        return [n for n in self.names if self.kinds[n] == "exact"]

    @property
    def trim_coupled(self) -> list[str]:
        return [n for n in self.names if self.kinds[n] == "trim_coupled"]

    @property
    def coverage_grade(self) -> str:
        """The evidence grade of "the family holds every member's linearisation" (module docstring)."""
        grades = ["bounded"] + (["sampled"] if self.trim_coupled else [])
        return weakest(grades)

    def affine_A(self, values: Mapping[str, float]) -> np.ndarray:
        """``A0 + sum_i (p_i - p0_i) A_i`` at ``values`` (parameters not named stay nominal)."""
        A = self.A0.copy()
        for p in self.parameters:
            if p.name in values:
                A = A + (float(values[p.name]) - p.nominal) * self.A_terms[p.name]
        return A

    def restricted(self, names: Sequence[str]) -> ParametricModel:
        """The sub-family of the parameters ``names`` only (the others held at nominal); its remainder is the
        measured one when any of them is trim-coupled, else zero (exact parameters). The input-scaled remainder
        was measured with every parameter of the box: a strict sub-family keeps none (no
        :func:`whole_box_family`)."""
        keep = [p for p in self.parameters if p.name in set(names)]
        coupled = any(self.kinds[p.name] == "trim_coupled" for p in keep)

        def rem(r):
            return r if coupled else np.zeros_like(r)

        return dataclasses.replace(
            self, parameters=tuple(keep), kinds={p.name: self.kinds[p.name] for p in keep},
            A_terms={p.name: self.A_terms[p.name] for p in keep}, A_remainder=rem(self.A_remainder),
            P_terms={p.name: self.P_terms[p.name] for p in keep}, K_terms={p.name: self.K_terms[p.name] for p in keep},
            P_remainder={k: rem(v) for k, v in self.P_remainder.items()},
            K_remainder={k: rem(v) for k, v in self.K_remainder.items()},
            A_coupled=rem(self.A_coupled), P_coupled={k: rem(v) for k, v in self.P_coupled.items()},
            K_coupled={k: rem(v) for k, v in self.K_coupled.items()},
            remainder_samples=self.remainder_samples if coupled else 0,
            remainder_vertices=self.remainder_vertices if coupled else 0,
            remainder_growth=self.remainder_growth if coupled else 0.0,
            S_terms={k: v for k, v in self.S_terms.items() if k in {p.name for p in keep}},
            S_remainder=self.S_remainder if coupled and len(keep) == len(self.parameters) else None,
            S_remainder_growth=self.S_remainder_growth if coupled else math.nan,
        )

    def evidence(self) -> dict[str, Any]:
        """Plain data on how the family was built and what it rests on (for a result's ``verification``)."""
        return {
            "parameters": len(self.parameters),
            "exact": self.exact,
            "trim_coupled": self.trim_coupled,
            "left_out": dict(self.left_out),
            "terms": "secant of each re-trimmed, re-linearised member over the parameter's whole range",
            "affinity_defect": self.affinity_defect,
            "remainder": ("zero: every parameter is exact" if not self.trim_coupled else
                          f"entrywise maximum over {self.remainder_samples} re-trimmed members "
                          f"({self.remainder_vertices} vertices of the trim-coupled sub-box, the rest interior); "
                          f"measured, not proven"),
            "remainder_max": float(np.max(self.A_remainder)) if self.A_remainder.size else 0.0,
            "remainder_norm2": float(np.linalg.norm(self.A_remainder, 2)) if self.A_remainder.size else 0.0,
            "remainder_growth": self.remainder_growth,
            "coverage_grade": self.coverage_grade,
        }


def _check_parameters(base: Scenario, params: Sequence[ParameterRange]) -> None:
    names = [p.name for p in params]
    if len(set(names)) != len(names):
        dup = next(n for n in names if names.count(n) > 1)
        raise ParameterError(f"parametric_model: parameter '{dup}' is given twice")
    # a name the scenario does not have is a named error here, before any member is trimmed
    apply_values(base, {p.name: p.nominal for p in params})


def _vertex_design(m: int, count: int, rng: np.random.Generator) -> np.ndarray:
    """Every vertex of ``[-1, 1]^m`` when there are at most ``min(count, MAX_ENUMERATED_VERTICES)``, else
    ``count`` distinct seeded random ones (fewer when duplicates were drawn)."""
    if 2 ** m <= min(count, MAX_ENUMERATED_VERTICES):
        grid = ((np.arange(2 ** m)[:, None] >> np.arange(m)[None, :]) & 1).astype(float)
        return 2.0 * grid - 1.0
    if count == 0:
        return np.zeros((0, m))
    return np.unique(rng.choice([-1.0, 1.0], size=(count, m)), axis=0)


def parametric_model(
    base: Scenario,
    parameters: Sequence[ParameterRange],
    *,
    reference_deg: Sequence[float],
    disturbance: str = "constant",
    trim_tol: float = 1e-9,
    eps: float = LINEARIZE_EPS,
    vertices: int = 16,
    interior: int = 8,
    seed: int = 29,
    check_affinity: bool = False,
) -> ParametricModel:
    """Build the affine family and its remainder at one operating point (module docstring).

    Parameters
    ----------
    base : Scenario
        The nominal scenario (its values are the parameters' nominal values; each ``ParameterRange.nominal``
        must equal the scenario's value, checked).
    parameters : sequence of ParameterRange
        The box. Entries of :data:`NO_EFFECT` are left out (recorded with their reason).
    reference_deg, disturbance, trim_tol, eps
        The operating point and its trim and linearisation (:func:`member_linearisation`).
    vertices, interior : int
        Remainder design: vertices of the trim-coupled sub-box (all of them when there are at most this many,
        else a seeded random subset of this size) and seeded uniform interior points.
    seed : int
    check_affinity : bool
        Build the exact parameters' terms from re-trimmed whole-loop members (two each) and measure
        :attr:`ParametricModel.affinity_defect`, instead of from the plant block alone at the nominal trim
        (the default: what the structure allows, and about a tenth of the cost).

    Raises
    ------
    ParameterError
        A parameter the scenario does not have, a nominal that is not the scenario's value, a disturbance
        mode or design size out of its domain.
    TrimError
        The nominal member or one of the evaluated members has no operating point.
    """
    import time

    t0 = time.perf_counter()
    if disturbance not in DISTURBANCE_MODES:
        raise ParameterError(f"parametric_model: disturbance must be one of {DISTURBANCE_MODES}; got {shown(disturbance)}")
    for k, v in (("vertices", vertices), ("interior", interior)):
        if not isinstance(v, int) or isinstance(v, bool) or not 0 <= v <= 100_000:
            raise ParameterError(f"parametric_model: {k} must be an integer in [0, 100000]; got {shown(v)}")
    ref = tuple(float(a) for a in reference_deg)
    if len(ref) != 3:
        raise ParameterError(f"parametric_model: reference_deg must be 3 angles [deg]; got {shown(reference_deg)}")
    params = list(parameters)
    for p in params:
        if not isinstance(p, ParameterRange):
            raise ParameterError(f"parametric_model: parameters must be ParameterRange; got {shown(p)}")
    _check_parameters(base, params)
    for p in params:
        actual = _element(base, p)
        if not math.isclose(actual, p.nominal, rel_tol=1e-12, abs_tol=1e-15):
            raise ParameterError(f"parametric_model: {p.name}: nominal = {p.nominal:g} is not the scenario's value "
                                 f"{actual:g}")
    left_out = {p.name: NO_EFFECT[next(k for k in NO_EFFECT if p.name.startswith(k))]
                for p in params if classify(p.name, ref) == "no_effect"}
    kept = [p for p in params if p.name not in left_out]
    kinds = {p.name: classify(p.name, ref) for p in kept}
    kw = dict(reference_deg=ref, disturbance=disturbance, trim_tol=trim_tol, eps=eps)
    nominal = member_linearisation(base, {}, **kw)
    A0, P0m, K0m = nominal.A, _mats(nominal.P), _mats(nominal.K)
    n_eval = 1
    A_terms, P_terms, K_terms = {}, {}, {}
    defect = 0.0 if check_affinity or plant_rows_missing(nominal) else math.nan  # NaN: not measured
    plant_rows = _plant_embedding(nominal)
    scaler = _input_scaler(nominal)
    S_terms: dict[str, np.ndarray] = {}
    for p in kept:
        w = p.hi - p.lo
        if kinds[p.name] == "exact" and plant_rows is not None and not check_affinity:
            # the structure (module docstring): the trim does not move and only the plant's equations change, so
            # the term is the plant block's own secant at the nominal trim, embedded in the loop's rows
            lo_P, hi_P = (_plant_at(base, nominal, {p.name: v}, kw) for v in (p.lo, p.hi))
            P_terms[p.name] = tuple((a - b) / w for a, b in zip(_mats(hi_P), _mats(lo_P)))
            K_terms[p.name] = tuple(np.zeros_like(m) for m in K0m)
            A_terms[p.name] = plant_rows(P_terms[p.name][0], P_terms[p.name][1])
            continue
        lo = member_linearisation(base, {p.name: p.lo}, **kw)
        hi = member_linearisation(base, {p.name: p.hi}, **kw)
        n_eval += 2
        A_terms[p.name] = (hi.A - lo.A) / w
        if kinds[p.name] == "trim_coupled" and scaler is not None:
            S_terms[p.name] = ((scaler(hi.A, hi.trim.u) - scaler(lo.A, lo.trim.u))
                               / (coordinate(p, p.hi) - coordinate(p, p.lo)))
        P_terms[p.name] = tuple((a - b) / w for a, b in zip(_mats(hi.P), _mats(lo.P)))
        K_terms[p.name] = tuple((a - b) / w for a, b in zip(_mats(hi.K), _mats(lo.K)))
        if kinds[p.name] == "exact":
            t = (p.nominal - p.lo) / w
            for m0, a, b in [(A0, lo.A, hi.A), *zip(P0m, _mats(lo.P), _mats(hi.P)), *zip(K0m, _mats(lo.K), _mats(hi.K))]:
                if m0.size:
                    defect = max(defect, float(np.max(np.abs(m0 - (a + t * (b - a))))))
    coupled = [p for p in kept if kinds[p.name] == "trim_coupled"]
    R_A = np.zeros_like(A0)
    R_S = np.zeros_like(A0) if coupled and scaler is not None else None
    S_growth = math.nan
    R_P = {k: np.zeros_like(m) for k, m in zip(_MATS, P0m)}
    R_K = {k: np.zeros_like(m) for k, m in zip(_MATS, K0m)}
    C_A = np.zeros_like(A0)
    C_P = {k: np.zeros_like(m) for k, m in zip(_MATS, P0m)}
    C_K = {k: np.zeros_like(m) for k, m in zip(_MATS, K0m)}
    samples, n_vert, growth = 0, 0, 0.0
    if coupled:
        rng = np.random.default_rng(seed)
        V = _vertex_design(len(coupled), vertices, rng)
        I = rng.uniform(-1.0, 1.0, size=(interior, len(coupled)))
        design = np.vstack([V, I])
        n_vert = len(V)
        half_max = None
        for k, row in enumerate(design):
            values = {p.name: scaled_value(p, float(d)) for p, d in zip(coupled, row)}
            mem = member_linearisation(base, values, **kw)
            n_eval += 1
            dv = {p.name: values[p.name] - p.nominal for p in coupled}
            aff = A0 + sum(dv[n] * A_terms[n] for n in dv)
            R_A = np.maximum(R_A, np.abs(mem.A - aff))
            C_A = np.maximum(C_A, np.abs(mem.A - A0))
            for R, Cd, mats0, terms, sysm in ((R_P, C_P, P0m, P_terms, mem.P), (R_K, C_K, K0m, K_terms, mem.K)):
                for i, key in enumerate(_MATS):
                    affm = mats0[i] + sum(dv[n] * terms[n][i] for n in dv)
                    R[key] = np.maximum(R[key], np.abs(_mats(sysm)[i] - affm))
                    Cd[key] = np.maximum(Cd[key], np.abs(_mats(sysm)[i] - mats0[i]))
            if k == len(design) // 2 - 1:
                half_max = R_A.copy()
        samples = len(design)
        if half_max is not None:
            with np.errstate(divide="ignore", invalid="ignore"):
                top = float(np.max(half_max))
                growth = float(np.max(R_A) / top - 1.0) if top > 0 else 0.0
    if R_S is not None:
        # the whole box's remainder: a design of its own over EVERY kept parameter (the exact ones too: their
        # products with the trim-coupled ones are small but not zero), in the input-scaled coordinates
        R_S, S_growth, n_more = _whole_box_remainder(base, kept, kinds, A0, A_terms, S_terms, scaler, kw,
                                                     vertices, interior, seed)
        n_eval += n_more
    return ParametricModel(
        reference_deg=ref, disturbance=disturbance, parameters=tuple(kept), kinds=kinds, left_out=left_out,
        state_names=list(nominal.trim.state_names), A0=A0, A_terms=A_terms, A_remainder=R_A,
        P0=nominal.P, K0=nominal.K, P_terms=P_terms, K_terms=K_terms, P_remainder=R_P, K_remainder=R_K,
        A_coupled=C_A, P_coupled=C_P, K_coupled=C_K,
        affinity_defect=defect, remainder_samples=samples, remainder_vertices=n_vert, remainder_growth=growth,
        nominal_max_real_pole=float(np.max(np.linalg.eigvals(A0).real)), evaluations=n_eval,
        elapsed_s=time.perf_counter() - t0,
        input_states=tuple(int(i) for i in scaler.states) if scaler is not None else (),
        nominal_u=tuple(float(v) for v in nominal.trim.u),
        S_terms=S_terms, S_remainder=R_S, S_remainder_growth=S_growth,
        S_samples=(vertices + interior, vertices) if R_S is not None else (0, 0),
    )


def _whole_box_affine(params: Sequence[ParameterRange], kinds: Mapping[str, str], A0: np.ndarray,
                      A_terms: Mapping[str, np.ndarray], S_terms: Mapping[str, np.ndarray],
                      values: Mapping[str, float]) -> np.ndarray:
    """The affine part of :func:`whole_box_family` (untruncated terms) at ``values`` (names not given: nominal)."""
    A = A0.copy()
    for p in params:
        if p.name in values:
            if kinds[p.name] == "exact":
                A = A + (float(values[p.name]) - p.nominal) * A_terms[p.name]
            else:
                A = A + (coordinate(p, values[p.name]) - coordinate(p, p.nominal)) * S_terms[p.name]
    return A


def _whole_box_remainder(base, kept, kinds, A0, A_terms, S_terms, scaler, kw, vertices, interior, seed,
                         scale: float = 1.0):
    """``(R, growth, members)``: the entrywise ``|A~(p) - affine|`` over ``vertices`` seeded random vertices and
    ``interior`` interior points of the box of every kept parameter scaled by ``scale``, re-trimmed and
    re-linearised without ``P``, ``K``; ``growth`` as :attr:`ParametricModel.remainder_growth`."""
    rng = np.random.default_rng([int(seed), 7])
    design = np.vstack([rng.choice([-1.0, 1.0], size=(vertices, len(kept))),
                        rng.uniform(-1.0, 1.0, size=(interior, len(kept)))]) * float(scale)
    R = np.zeros_like(A0)
    half = None
    for k, row in enumerate(design):
        values = {p.name: scaled_value(p, float(d)) for p, d in zip(kept, row)}
        mem = member_linearisation(base, values, **{**kw, "loops": False})
        R = np.maximum(R, np.abs(scaler(mem.A, mem.trim.u) - _whole_box_affine(kept, kinds, A0, A_terms, S_terms,
                                                                                values)))
        if k == len(design) // 2 - 1:
            half = R.copy()
    growth = 0.0
    if half is not None and float(np.max(half)) > 0:
        growth = float(np.max(R) / float(np.max(half)) - 1.0)
    return R, growth, len(design)


def plant_rows_missing(nominal: MemberLinearisation) -> bool:
    """Whether the exact terms must come from whole-loop members (no ``controller_u`` states: a user's law)."""
    return _plant_embedding(nominal) is None


def _plant_embedding(nominal: MemberLinearisation):
    """``f(A_P, B_P)``: a plant term in the closed loop's rows (plant states and the law's ``u`` states), or None
    when the loop holds ``u`` in no state named ``controller_u[k]`` (a user's law: then every term is built from
    whole-loop members)."""
    names = nominal.trim.state_names
    sl = nominal.trim.block_slices["plant"]
    rows = np.arange(len(names))[sl]
    try:
        ucols = np.array([names.index(f"controller_u[{k}]") for k in range(nominal.P.ninputs)])
    except ValueError:
        return None

    def embed(A_P: np.ndarray, B_P: np.ndarray) -> np.ndarray:
        A = np.zeros((len(names), len(names)))
        A[np.ix_(rows, rows)] = A_P
        A[np.ix_(rows, ucols)] = B_P
        return A

    return embed


def _plant_at(base: Scenario, nominal: MemberLinearisation, values: Mapping[str, float], kw: Mapping) -> ct.StateSpace:
    """The plant block of the member ``values`` linearised at the nominal trim (:func:`~.trim.linearize`)."""
    from .loops import U_NAMES, Y_NAMES
    from .trim import linearize

    sc = member_scenario(base, values, reference_deg=kw["reference_deg"], disturbance=kw["disturbance"])
    loop = _loop_for(sc)
    plant = next(b for b in loop.system.syslist if b.name == "plant")
    return linearize(plant, nominal.trim.block_state("plant"), nominal.trim.u, params=loop.params_for(sc),
                     eps=kw["eps"], name="P", inputs=U_NAMES, outputs=Y_NAMES)


def _element(scenario: Scenario, p: ParameterRange) -> float:
    obj: Any = scenario
    for part in p.path.split("."):
        obj = getattr(obj, part)
    arr = np.asarray(obj, dtype=float)
    return float(arr[p.index]) if p.index else float(arr)


# --------------------------------------------------------------------------- the input-scaled coordinates

#: Box entries (path prefixes) the Jacobian depends on through their reciprocal: the inertia scale divides
#: the actuator's acceleration ``g(u) / inertia_scale`` in the plant (module docstring, "The whole box"), so
#: the input-scaled matrix is affine in ``1 / inertia_scale``, not in the scale itself.
RECIPROCAL = ("plant.inertia_scale",)

#: A trim-coupled parameter's input-scaled term is factored by the SVD at singular values above this fraction
#: of ``||A0||_2``; the part below (the linearisation's differencing noise: the disturbance scale's whole term
#: is of that size) is added to the remainder, times the parameter's largest excursion (:func:`whole_box_family`).
TERM_RTOL = 1e-9


def coordinate(p: ParameterRange, value: float) -> float:
    """The coordinate the input-scaled family is affine in: ``1 / value`` for :data:`RECIPROCAL` entries, else
    ``value`` itself."""
    return 1.0 / float(value) if p.name.startswith(RECIPROCAL) else float(value)


def coordinate_ureal(p: ParameterRange) -> UReal:
    """The LFT parameter of :func:`coordinate`: ``p.ureal`` itself, or for a reciprocal entry the UReal
    ``1/name`` on ``[1/hi, 1/lo]``, whose normalised ``delta`` is minus that of ``p``: the bilinear map of an
    asymmetric range (:meth:`~kkv_analysis.linear.uncertain.UReal.value`) gives ``1 / p(delta) = q(-delta)``
    exactly for a symmetric range of ``p`` (``p = p0 (1 + c delta)``), so a scale ``k`` is the same box in
    either coordinate (``tests/test_kkv_uncertain.py`` checks it)."""
    if not p.name.startswith(RECIPROCAL):
        return p.ureal
    if not p.lo > 0:
        raise ParameterError(f"{p.name}: a reciprocal coordinate needs a positive range; got [{p.lo:g}, {p.hi:g}]")
    return UReal(f"1/{p.name}", 1.0 / p.nominal, 1.0 / p.hi, 1.0 / p.lo)


class _InputScaler:
    """``A -> T A T^-1`` with ``T = diag(1, ..., s_k, ...)``, ``s_k = g'(u_k*) / g'(u0_k*)`` on the law's command
    states ``controller_u[k]`` (:func:`input_scaled`)."""

    def __init__(self, states: np.ndarray, slope0: np.ndarray, actuator) -> None:
        self.states, self.slope0, self.actuator = states, slope0, actuator

    def slope_ratio(self, u: np.ndarray) -> np.ndarray:
        from ..blocks.actuator import g_slope

        a = self.actuator
        return g_slope(np.asarray(u, dtype=float), a.code, a.a, a.b) / self.slope0

    def __call__(self, A: np.ndarray, u: np.ndarray) -> np.ndarray:
        t = np.ones(A.shape[0])
        t[self.states] = self.slope_ratio(u)
        return A * t[:, None] / t[None, :]


def _input_scaler(nominal: MemberLinearisation) -> _InputScaler | None:
    """The input scaling of the loop of ``nominal`` (its command states and ``g'`` at its trim), or None when
    the loop has no ``controller_u[k]`` states or ``g'(u0*)`` is not positive (no such coordinates)."""
    names = nominal.trim.state_names
    try:
        states = np.array([names.index(f"controller_u[{k}]") for k in range(len(nominal.trim.u))])
    except ValueError:
        return None
    from ..blocks.actuator import g_slope

    a = nominal.scenario.actuator
    slope0 = g_slope(np.asarray(nominal.trim.u, dtype=float), a.code, a.a, a.b)
    if not np.all(np.isfinite(slope0)) or not np.all(slope0 > 0):
        return None
    return _InputScaler(states, slope0, a)


def input_scaled(model: ParametricModel, member: MemberLinearisation) -> np.ndarray:
    """A re-trimmed member's closed-loop matrix in the input-scaled coordinates of ``model``'s nominal point.

    ``T A T^-1`` with ``T = diag(1, ..., s_k, ...)``, ``s_k = g'(u_k*) / g'(u0_k*)`` on the command states
    ``controller_u[k]`` (``u*`` the member's trim command, ``u0*`` the nominal's): the state ``s_k u_k`` is the
    command's acceleration-level increment. A similarity, so the member's eigenvalues are unchanged; in these
    coordinates the law's division by ``g'(u*)`` (61) and the plant's ``g'(u*) / inertia_scale`` (8) cancel,
    which removes the trim's dependence on the disturbance scale and ``B_h`` from the loop (module docstring).

    Raises
    ------
    ParameterError
        ``model`` has no input states (:attr:`ParametricModel.input_states`).
    """
    if not model.input_states:
        raise ParameterError("input_scaled: the model has no controller_u[k] states (or g'(u0*) <= 0): no input-"
                             "scaled coordinates")
    a = member.scenario.actuator
    from ..blocks.actuator import g_slope

    slope0 = g_slope(np.asarray(model.nominal_u, dtype=float), a.code, a.a, a.b)
    return _InputScaler(np.array(model.input_states), slope0, a)(np.asarray(member.A, dtype=float), member.trim.u)


# --------------------------------------------------------------------------- the LFTs

#: An entry of a measured deviation bound at or below this fraction of ``max(|M0_ij|, 1)`` is left out of the
#: complex block's support: at that size it is the linearisation's own differencing error (which the grade
#: ``bounded`` of every KKV verdict states), not a dependence on the parameters; what the block covers is
#: every entry of the rows and columns that hold a larger one.
SUPPORT_RTOL = 1e-9


def _stacked(mats: Sequence[np.ndarray], n: int, m: int, q: int) -> np.ndarray:
    A, B, C, D = (np.asarray(x, dtype=float).reshape(s) for x, s in zip(mats, ((n, n), (n, m), (q, n), (q, m))))
    return np.block([[A, B], [C, D]])


def _lft_family(nominal: ct.StateSpace, terms: Mapping[str, tuple], params: Mapping[str, UReal],
                deviation: Mapping[str, np.ndarray] | None, block_name: str):
    """``nominal`` with the real parameters' affine ``terms`` and, when ``deviation`` has entries above
    :data:`SUPPORT_RTOL`, the deviation enclosed by one complex block on its support.

    The block: ``[x'; y] += S_r Delta S_c^T [x; u]`` with ``S_r``, ``S_c`` selecting the support's rows of
    ``[x'; y]`` and columns of ``[x; u]``, ``||Delta||_2 <= ||R_sub||_2 (1 + 1e-12)``: every deviation ``E``
    with ``|E| <= R`` on the support is a member (``||E_sub||_2 <= || |E_sub| ||_2 <= ||R_sub||_2``, the
    spectral norm being monotone in the entrywise absolute value; Horn and Johnson, Matrix Analysis,
    8.1.18). Restricted to its support, the block has ``rows x cols`` channels instead of the whole
    ``(n + q) x (n + m)`` of :func:`~kkv_analysis.linear.uncertain.from_parametric`'s remainder.
    """
    from .uncertain import from_parametric, uinterconnect, ultidyn

    n, m, q = nominal.nstates, nominal.ninputs, nominal.noutputs
    A0, B0, C0, D0 = (np.asarray(x, dtype=float) for x in (nominal.A, nominal.B, nominal.C, nominal.D))
    B0, C0, D0 = B0.reshape(n, m), C0.reshape(q, n), D0.reshape(q, m)
    in_labels = list(nominal.input_labels)
    out_labels = list(nominal.output_labels)
    rows = cols = np.zeros(0, dtype=int)
    Rsub = None
    if deviation:
        R = _stacked([deviation.get(k, np.zeros(1)) if k in deviation else np.zeros(s) for k, s in
                      zip(_MATS, ((n, n), (n, m), (q, n), (q, m)))], n, m, q)
        M0 = _stacked([A0, B0, C0, D0], n, m, q)
        keep = R > SUPPORT_RTOL * np.maximum(np.abs(M0), 1.0)
        rows, cols = np.flatnonzero(keep.any(axis=1)), np.flatnonzero(keep.any(axis=0))
        if rows.size:
            Rsub = R[np.ix_(rows, cols)]
    nr, nc = (rows.size, cols.size) if Rsub is not None else (0, 0)
    Sr = np.zeros((n + q, nr))
    Sr[rows, np.arange(nr)] = 1.0
    Sc = np.zeros((n + m, nc))
    Sc[cols, np.arange(nc)] = 1.0
    w_labels = [f"{block_name}_w[{i}]" for i in range(nr)]
    z_labels = [f"{block_name}_z[{i}]" for i in range(nc)]
    aug = ct.ss(A0, np.hstack([Sr[:n], B0]), np.vstack([Sc[:n].T, C0]),
                np.block([[np.zeros((nc, nr)), Sc[n:].T], [Sr[n:], D0]]),
                inputs=w_labels + in_labels, outputs=z_labels + out_labels)
    aug_terms = {}
    for name, (Ai, Bi, Ci, Di) in terms.items():
        Bi, Ci, Di = (np.asarray(x, dtype=float) for x in (Bi, Ci, Di))
        aug_terms[name] = (np.asarray(Ai, dtype=float), np.hstack([np.zeros((n, nr)), Bi.reshape(n, m)]),
                           np.vstack([np.zeros((nc, n)), Ci.reshape(q, n)]),
                           np.block([[np.zeros((nc, nr)), np.zeros((nc, m))], [np.zeros((q, nr)), Di.reshape(q, m)]]))
    G = from_parametric(aug, aug_terms, {k: params[k] for k in aug_terms})
    if Rsub is None:
        return G, None
    bound = float(np.linalg.norm(Rsub, 2)) * (1.0 + 1e-12)
    blk = ultidyn(block_name, (nr, nc), bound)
    blk = dataclasses.replace(blk, input_labels=tuple(z_labels), output_labels=tuple(w_labels))
    fam = uinterconnect([G, blk], inplist=in_labels, outlist=out_labels)
    support = {"rows": int(nr), "cols": int(nc), "bound": bound,
               "entries_dropped": int(np.sum((R > 0) & ~keep)) if deviation else 0}
    return fam, support


def closed_loop_family(model: ParametricModel, *, coupled: bool = True):
    """The linearised closed loop ``x' = A(p) x`` as an uncertain system, and the complex block's support.

    The exact parameters are real scalars of the LFT (their secant terms, which are their derivatives);
    with ``coupled`` (and trim-coupled parameters in the model), the whole deviation they cause
    (:attr:`ParametricModel.A_coupled`) is one complex block on its support (:func:`_lft_family`). Without,
    the family is the sub-box of the exact parameters, the trim-coupled ones at nominal. A dummy input and
    output (zero ``B`` and ``C``) give the LFT its external channels; stability does not see them.

    Returns
    -------
    (UncertainSystem, dict or None)
        The family, and ``{"rows", "cols", "bound", "entries_dropped"}`` of the block (None without one).
    """
    keep = kept_states(model, coupled)
    ix = np.ix_(keep, keep)
    n = keep.size
    nominal = ct.ss(model.A0[ix], np.zeros((n, 1)), np.zeros((1, n)), np.zeros((1, 1)), inputs=["v"], outputs=["s"],
                    states=[model.state_names[i] for i in keep])
    exact = model.exact
    terms = {k: (model.A_terms[k][ix], np.zeros((n, 1)), np.zeros((1, n)), np.zeros((1, 1))) for k in exact}
    params = {p.name: p.ureal for p in model.parameters if p.name in exact}
    dev = {"A": model.A_coupled[ix]} if coupled and model.trim_coupled else None
    return _lft_family(nominal, terms, params, dev, "trim_coupled")


def _whole_box_terms(model: ParametricModel, scale: float = 1.0):
    """The pieces of :func:`whole_box_family`: ``(mats, params, ranks, R, dropped)`` with ``R`` the entrywise
    remainder bound, the dropped parts of the terms counted at their largest excursion on the box scaled by
    ``scale`` (``dropped``: name -> that part times that excursion)."""
    if model.S_remainder is None:
        raise ParameterError("whole_box_family: the model has no input-scaled family (no trim-coupled parameters, "
                             "or no controller_u[k] states with g'(u0*) > 0)")
    A0 = model.A0
    iu = np.array(model.input_states, dtype=int)
    tol = TERM_RTOL * float(np.linalg.norm(A0, 2))
    R = np.array(model.S_remainder, dtype=float)
    mats: dict[str, np.ndarray] = {}
    params: dict[str, UReal] = {}
    ranks: dict[str, int] = {}
    dropped: dict[str, np.ndarray] = {}
    for p in model.parameters:
        if model.kinds[p.name] == "exact":
            M = model.A_terms[p.name]
            if np.any(M[iu, :] != 0) or np.any(M[:, iu] != 0):
                raise ParameterError(f"whole_box_family: the exact term of {p.name} has an entry in a command "
                                     "state's row or column: the input scaling would make it a product")
            q = p.ureal
        else:
            U_, sv, Vt = np.linalg.svd(model.S_terms[p.name])
            r = int(np.sum(sv > tol))
            M = (U_[:, :r] * sv[:r]) @ Vt[:r]
            q = coordinate_ureal(p)
            reach = max(abs(q.value(scale) - q.nominal), abs(q.value(-scale) - q.nominal))
            dropped[q.name] = np.abs(model.S_terms[p.name] - M) * reach
            R = R + dropped[q.name]
        ranks[q.name] = int(np.linalg.matrix_rank(M, tol=tol)) if np.any(M) else 0
        if ranks[q.name]:
            mats[q.name], params[q.name] = M, q
    return mats, params, ranks, R, dropped


#: :func:`whole_box_family`'s remainder block is the measured remainder divided by this: the remainder is the
#: linearisation's differencing noise, which does not shrink with the box, so the block scaled by any proven
#: scale ``k >= WHOLE_BOX_MIN_SCALE`` still covers what was measured on the whole box (at scale 1).
WHOLE_BOX_MIN_SCALE = 0.25


def whole_box_family(model: ParametricModel, *, min_scale: float = WHOLE_BOX_MIN_SCALE):
    """The linearised closed loop over the WHOLE box, every kept parameter a real scalar of the LFT.

    In the input-scaled coordinates (:func:`input_scaled`; a similarity per member, so the same eigenvalues)
    the family is ``A~(p) = A0 + sum_i (c_i(p) - c_i0) S_i + E(p)``: the exact parameters with their terms
    (``T`` leaves them unchanged: they have no entry in a command state's row or column, checked), the
    trim-coupled ones with their input-scaled secants :attr:`ParametricModel.S_terms` in the coordinate
    :func:`coordinate` (the inertia scale's reciprocal: :func:`coordinate_ureal`), each factored at its
    numerical rank (:data:`TERM_RTOL`; the dropped part ``D_i`` is added to the remainder as
    ``|D_i| max|c_i - c_i0|``), and ``E`` enclosed by one complex block on its support bounded by the
    entrywise remainder (:attr:`ParametricModel.S_remainder` plus the dropped parts; :func:`_lft_family`).
    The remainder is measured on re-trimmed members (grade ``sampled``) and is, for the KKV loop, of the size
    of the linearisation's differencing noise, which does not shrink with the scale: the block's bound is the
    measured one divided by ``min_scale`` (:data:`WHOLE_BOX_MIN_SCALE`), and a bound below 1 is checked to
    cover the remainder measured on its own scaled box (:func:`whole_box_coverage`; the study records it as
    ``kkv_coverage_at_lower``).

    Returns
    -------
    (UncertainSystem, dict)
        The family (dummy input and output as :func:`closed_loop_family`), and ``{"rows", "cols", "bound",
        "entries_dropped", "remainder_max", "ranks", "states", "lft_states"}`` (``ranks``: each parameter's
        channels; ``bound`` NaN and ``rows = cols = 0`` without a block).

    Raises
    ------
    ParameterError
        The model has no input-scaled family (:attr:`ParametricModel.S_remainder` is None), or an exact term
        has an entry in a command state's row or column.
    """
    mats, params, ranks, R, _ = _whole_box_terms(model)
    A0 = model.A0
    n = A0.shape[0]
    entered = np.zeros((n, n), dtype=bool)
    for M in mats.values():
        entered |= M != 0
    entered |= R > SUPPORT_RTOL * np.maximum(np.abs(A0), 1.0)
    keep = _kept(A0, entered)
    ix = np.ix_(keep, keep)
    k = keep.size
    nominal = ct.ss(A0[ix], np.zeros((k, 1)), np.zeros((1, k)), np.zeros((1, 1)), inputs=["v"], outputs=["s"],
                    states=[model.state_names[i] for i in keep])
    terms = {nm: (M[ix], np.zeros((k, 1)), np.zeros((1, k)), np.zeros((1, 1))) for nm, M in mats.items()}
    if isinstance(min_scale, bool) or not isinstance(min_scale, (int, float)) or not 0 < min_scale <= 1:
        raise ParameterError(f"whole_box_family: min_scale must be a number in (0, 1]; got {shown(min_scale)}")
    fam, support = _lft_family(nominal, terms, params, {"A": R[ix] / float(min_scale)}, "remainder")
    info = dict(support or {"rows": 0, "cols": 0, "bound": math.nan, "entries_dropped": 0})
    info.update(remainder=R / float(min_scale), remainder_max=float(np.max(R)), min_scale=float(min_scale), ranks=ranks, states=int(n), lft_states=int(k),
                keep=[int(i) for i in keep])
    return fam, info


def whole_box_coverage(model: ParametricModel, base: Scenario, scale: float, info: Mapping[str, Any], *,
                       samples: int, seed: int) -> dict[str, Any]:
    """Whether the remainder block of :func:`whole_box_family`, scaled by ``scale``, covers the remainder measured
    on the box scaled by ``scale`` (a bound below 1 needs it: the block's bound was measured at scale 1).

    The deviation of a member from the LFT's affine part is its measured remainder
    (:func:`input_scaled_remainder`, ``samples`` vertices and interior points) plus the terms' dropped parts at
    the scaled excursion; it must lie on the block's support and have ``||.||_2 <= scale * bound`` there.
    Returns ``{"scale", "deviation_norm", "block_bound_at_scale", "holds", "samples"}``.
    """
    keep = np.array(info["keep"], dtype=int)
    *_, R1, _ = _whole_box_terms(model)
    _, _, _, _, dropped = _whole_box_terms(model, scale)
    Rk = input_scaled_remainder(model, base, scale, samples=samples, seed=seed) + sum(dropped.values())
    A0 = model.A0[np.ix_(keep, keep)]
    R1, Rk = R1[np.ix_(keep, keep)], Rk[np.ix_(keep, keep)]
    on = R1 > SUPPORT_RTOL * np.maximum(np.abs(A0), 1.0)
    rows, cols = np.flatnonzero(on.any(axis=1)), np.flatnonzero(on.any(axis=0))
    outside = Rk.copy()
    outside[np.ix_(rows, cols)] = 0.0
    dev = (math.inf if np.any(outside > SUPPORT_RTOL * np.maximum(np.abs(A0), 1.0))
           else float(np.linalg.norm(Rk[np.ix_(rows, cols)], 2)))
    at = float(scale) * float(info["bound"])
    return {"scale": float(scale), "deviation_norm": dev, "block_bound_at_scale": at, "holds": bool(dev <= at),
            "samples": 2 * int(samples)}


def physical_values(model: ParametricModel, lft_values: Mapping[str, float]) -> dict[str, float]:
    """A member of :func:`whole_box_family` (LFT parameter name -> value) as box entries (name -> physical
    value): a reciprocal coordinate ``1/name`` back to ``name``."""
    out = {}
    for k, v in lft_values.items():
        out[k[2:] if k.startswith("1/") else k] = 1.0 / float(v) if k.startswith("1/") else float(v)
    return out


def input_scaled_remainder(model: ParametricModel, base: Scenario, scale: float, *, samples: int,
                           seed: int) -> np.ndarray:
    """The entrywise remainder ``|A~(p) - affine|`` of :func:`whole_box_family` measured on the box scaled by
    ``scale``: ``samples`` seeded vertices and as many interior points of the box of every kept parameter,
    re-trimmed and re-linearised (the coverage check of a bound below 1)."""
    scaler = _InputScaler(np.array(model.input_states), None, base.actuator)
    from ..blocks.actuator import g_slope

    a = base.actuator
    scaler.slope0 = g_slope(np.asarray(model.nominal_u, dtype=float), a.code, a.a, a.b)
    kw = dict(reference_deg=model.reference_deg, disturbance=model.disturbance)
    R, _, _ = _whole_box_remainder(base, list(model.parameters), model.kinds, model.A0, model.A_terms, model.S_terms,
                                   scaler, kw, samples, samples, seed, scale)
    return R


def kept_states(model: ParametricModel, coupled: bool = True) -> np.ndarray:
    """Indices of the closed loop's states the LFT keeps: those the uncertainty can reach and see.

    The uncertainty enters ``A(p)`` in the rows and columns of its terms (the exact parameters') and, with
    ``coupled``, of the trim-coupled block's support (:data:`SUPPORT_RTOL`). On the exact zero pattern of
    ``A0`` and those terms, a state is *reached* when an entered row drives it (transitively) and *seen*
    when it drives (transitively) an entered column. The states neither reached nor seen form blocks that
    are triangular to the rest for every member: nothing reached drives an unreached state, and an unseen
    state drives nothing seen, while the uncertain entries lie in reached rows and seen columns. So the
    eigenvalues of every member are those of its kept block and of the fixed dropped block
    ``A0[dropped, dropped]``, and when that block is Hurwitz (checked: real parts below ``-1e-6`` times
    the modulus) the family is stable exactly when its kept block is. For the proposed law at a trim these
    are the reference prefilter (autonomous), the adaptive ``Delta G``-hat (at ``e1 = 0, omega = 0`` its
    linearisation is ``-eta_G sigma_G Delta G``-hat alone, and it enters ``beta_1`` through ``omega = 0``)
    and ``r`` (it enters only the RBF network, weighted by ``Theta``-hat ``= 0`` at the trim). When the
    dropped block is not Hurwitz nothing is dropped (the nominal loop is then unstable anyway).
    """
    n = model.A0.shape[0]
    entered = np.zeros((n, n), dtype=bool)
    for name in model.exact:
        entered |= model.A_terms[name] != 0
    if coupled and model.trim_coupled:
        entered |= model.A_coupled > SUPPORT_RTOL * np.maximum(np.abs(model.A0), 1.0)
    return _kept(model.A0, entered)


def _kept(A0: np.ndarray, entered: np.ndarray) -> np.ndarray:
    """:func:`kept_states` for the entries ``entered`` of ``A0`` that the uncertainty moves."""
    n = A0.shape[0]
    pattern = (A0 != 0) | entered
    reach, seen = entered.any(axis=1), entered.any(axis=0)
    while True:
        grown = reach | pattern[:, reach].any(axis=1)
        if np.array_equal(grown, reach):
            break
        reach = grown
    while True:
        grown = seen | pattern[seen, :].any(axis=0)
        if np.array_equal(grown, seen):
            break
        seen = grown
    keep = reach & seen
    if keep.all() or not keep.any():
        return np.arange(n)
    drop = np.flatnonzero(~keep)
    lam = np.linalg.eigvals(A0[np.ix_(drop, drop)])
    if not np.all(lam.real < -1e-6 * np.maximum(np.abs(lam), 1.0)):
        return np.arange(n)
    return np.flatnonzero(keep)


def loop_families(model: ParametricModel, *, coupled: bool = True) -> dict[str, Any]:
    """``P`` and ``K`` as uncertain systems and the loops ``L_i = -K P`` (input), ``L_o = -P K`` (output).

    As :func:`closed_loop_family`: exact parameters real (they enter ``P`` only), the trim-coupled
    deviation of each side one complex block (``P``: :attr:`ParametricModel.P_coupled`, ``K``:
    :attr:`ParametricModel.K_coupled`). The same parameter in ``P`` and ``K`` is one repeated parameter
    (:mod:`kkv_analysis.linear.uncertain`). Returns ``{"P", "K", "input", "output", "support"}``.
    """
    exact = model.exact
    params = {p.name: p.ureal for p in model.parameters if p.name in exact}
    P, sp = _lft_family(model.P0, {k: model.P_terms[k] for k in exact}, params,
                        model.P_coupled if coupled and model.trim_coupled else None, "trim_coupled_P")
    k_terms = {k: model.K_terms[k] for k in exact if any(np.any(x != 0) for x in model.K_terms[k])}
    K, sk = _lft_family(model.K0, k_terms, params, model.K_coupled if coupled and model.trim_coupled else None,
                        "trim_coupled_K")
    return {"P": P, "K": K, "input": -(K * P), "output": -(P * K), "support": {"P": sp, "K": sk}}


def block_tolerance(model: ParametricModel, omega: np.ndarray | None = None, *, deviation: np.ndarray | None = None,
                    keep: Sequence[int] | None = None) -> dict[str, float]:
    """How large a complex perturbation on the trim-coupled block's support the nominal loop tolerates.

    For one full complex block ``Delta`` closing ``x' = A0 x + S_r Delta S_c^T x``, the loop is stable for
    every ``||Delta||_2 < 1 / sup_w sigma_max(S_c^T (j w I - A0)^-1 S_r)`` (small gain) and that bound is tight
    for a full block. Evaluated on ``omega`` (default 400 log points from 1e-3 to 1e4 rad/s and the nominal
    poles' frequencies): a grid, so the supremum is sampled. Against the measured deviation bound
    ``||R_sub||_2`` it says the largest scale the complex enclosure can ever prove: ``tolerance / bound``.
    Returns ``{"tolerance", "frequency", "bound", "scale"}`` (all NaN without a block). ``deviation`` and
    ``keep``: another block's entrywise bound (full size) and the LFT's states (default the trim-coupled
    deviation :attr:`ParametricModel.A_coupled` on :func:`kept_states`; :func:`whole_box_family`'s remainder).
    """
    keep = kept_states(model) if keep is None else np.asarray(keep, dtype=int)
    A0 = model.A0[np.ix_(keep, keep)]
    R = (model.A_coupled if deviation is None else np.asarray(deviation, dtype=float))[np.ix_(keep, keep)]
    sel = R > SUPPORT_RTOL * np.maximum(np.abs(A0), 1.0)
    rows, cols = np.flatnonzero(sel.any(axis=1)), np.flatnonzero(sel.any(axis=0))
    nan = {"tolerance": math.nan, "frequency": math.nan, "bound": math.nan, "scale": math.nan}
    if rows.size == 0:
        return nan
    bound = float(np.linalg.norm(R[np.ix_(rows, cols)], 2))
    if omega is None:
        lam = np.linalg.eigvals(A0)
        omega = np.unique(np.concatenate([np.logspace(-3, 4, 400), np.abs(lam.imag[lam.imag > 0])]))
    tol, w_best = small_gain_tolerance(A0, rows, cols, omega)
    return {"tolerance": tol, "frequency": w_best, "bound": bound, "scale": tol / bound if bound > 0 else math.inf}


def small_gain_tolerance(A: np.ndarray, rows: np.ndarray, cols: np.ndarray, omega: np.ndarray) -> tuple[float, float]:
    """``(1 / max_w sigma_max(G(j w)), argmax)`` for ``G(s) = S_c^T (s I - A)^-1 S_r``, ``S_r`` / ``S_c`` the
    unit columns ``rows`` / ``cols``, over the frequencies ``omega`` [rad/s] (a grid: the maximum is sampled)."""
    eye = np.eye(A.shape[0])
    best, w_best = 0.0, math.nan
    for w in np.asarray(omega, dtype=float):
        G = np.linalg.solve(1j * w * eye - A, eye[:, rows])[cols]
        s = float(np.linalg.svd(G, compute_uv=False)[0])
        if s > best:
            best, w_best = s, float(w)
    return (1.0 / best if best > 0 else math.inf), w_best

"""The LMI layer of the proof audit: cvxpy semidefinite programs with an independent numpy check.

The audit uses LMIs for two questions about the proof of Ning et al. (2023):

* is the matrix ``Q`` of (30) positive definite, i.e. does ``-E^T Q E`` in
  (29)/(35)/(67) really supply the decay term ``2 lambda_min(Q)`` of the rate
  ``gamma`` in (68)?  Only the symmetric part ``sym(Q) = (Q + Q^T)/2`` enters
  the quadratic form ``E^T Q E``, so that is what is tested
  (:func:`positive_definite_margin`);
* where the printed argument fails, is there another quadratic certificate
  ``V = x^T P x`` of exponential decay, and at what rate
  (:func:`best_decay_rate`, :func:`certify_rate`), for one matrix or for one
  common ``P`` over a list of matrices (a gridded / polytopic operating region).

Rules (from the issue): a result is ``holds`` only when the solver reports
``optimal`` (``optimal_inaccurate`` does not count) **and** an independent
numpy eigenvalue check of the returned matrices passes with a stated margin.
Solver errors (near a feasibility boundary or otherwise) are caught and
reported as ``inconclusive``; they never raise.  The solver that gave the
final answer and its version, and the cvxpy version, are recorded in every
result.

Solvers: Clarabel (interior point, default) then SCS (first order, fallback).
"""

from __future__ import annotations

import importlib
import importlib.metadata
import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import cvxpy as cp
import numpy as np

from .items import FAILS, HOLDS, INCONCLUSIVE, VERDICTS

__all__ = [
    "DEFAULT_SOLVERS",
    "LMIResult",
    "SolveOutcome",
    "solve",
    "positive_definite_margin",
    "best_decay_rate",
    "certify_rate",
]

DEFAULT_SOLVERS: tuple[str, ...] = ("CLARABEL", "SCS")

#: Module whose ``__version__`` gives each solver's version.
_SOLVER_MODULES = {"CLARABEL": "clarabel", "SCS": "scs", "MOSEK": "mosek", "CVXOPT": "cvxopt", "ECOS": "ecos"}

#: Statuses that are a definite answer of the solver, in order of preference when no solver says optimal.
_DEFINITE = (cp.INFEASIBLE, cp.UNBOUNDED)

#: Condition number above which a quadratic certificate P is considered numerically meaningless;
#: an infeasibility certificate that rules out every P with cond(P) <= this counts as a proof of "fails".
KAPPA_MEANINGFUL = 1e8


# --------------------------------------------------------------------------- records


def _jsonable(x: Any) -> Any:
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    if isinstance(x, (np.bool_, bool)):
        return bool(x)
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, (np.floating, float)):
        return float(x)
    if isinstance(x, complex) or isinstance(x, np.complexfloating):
        return {"re": float(np.real(x)), "im": float(np.imag(x))}
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    return x


@dataclass(frozen=True)
class SolveOutcome:
    """What :func:`solve` reports about one cvxpy problem.

    Attributes
    ----------
    status : str
        The cvxpy status of the final answer (``"optimal"``, ``"infeasible"``,
        ``"optimal_inaccurate"``, ...) or ``"solver_error"`` if every solver failed.
    solver : str or None
        Name of the solver that gave the final answer (the last one tried if all failed).
    solver_version : str or None
        That solver's version.
    cvxpy_version : str
        ``cvxpy.__version__``.
    value : float or None
        The optimal value, when the status is optimal or optimal_inaccurate.
    attempts : tuple of dict
        One entry per solver tried, in order: ``solver``, ``version``, ``status``, and ``error``
        (the exception type and message) when it raised.
    installed_solvers : tuple of str
        ``cvxpy.installed_solvers()`` at the time of the solve.
    """

    status: str
    solver: str | None
    solver_version: str | None
    cvxpy_version: str
    value: float | None
    attempts: tuple[dict[str, Any], ...] = ()
    installed_solvers: tuple[str, ...] = ()

    @property
    def optimal(self) -> bool:
        """True only for status ``optimal`` (not ``optimal_inaccurate``)."""
        return self.status == cp.OPTIMAL


@dataclass(frozen=True)
class LMIResult:
    """The result of one LMI check.

    Attributes
    ----------
    status : str
        cvxpy status of the final solve, or ``"solver_error"``.
    solver, solver_version : str or None
        The solver that gave the final answer, and its version.
    cvxpy_version : str
        The cvxpy version.
    value : float or None
        The quantity computed: the PD margin ``t`` (:func:`positive_definite_margin`), the decay
        rate ``alpha`` (:func:`best_decay_rate`, :func:`certify_rate`); None if not found.
    matrices : dict of str to ndarray
        The returned matrices, e.g. ``"P"`` (the certificate), ``"symQ"``, ``"Z0"``.. (an
        infeasibility certificate).
    eig_check : dict
        The independent numpy eigenvalue check of those matrices: the eigenvalues tested, the
        margin required, the tolerance used and ``passed``.
    verdict : str
        One of :data:`kkv_analysis.audit.items.VERDICTS`.
    reason : str
        Why this verdict, in words (includes the solver trouble when inconclusive).
    details : dict
        Everything else worth recording: every solver attempt, the bisection history, bounds.
    """

    status: str
    solver: str | None
    solver_version: str | None
    cvxpy_version: str
    value: float | None
    matrices: dict[str, np.ndarray]
    eig_check: dict[str, Any]
    verdict: str
    reason: str
    details: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.verdict not in VERDICTS:
            raise ValueError(f"LMIResult.verdict must be one of {VERDICTS}; got {self.verdict!r}")

    def to_dict(self) -> dict[str, Any]:
        """A JSON-able dict (arrays become nested lists, numpy scalars Python scalars)."""
        return _jsonable({
            "status": self.status, "solver": self.solver, "solver_version": self.solver_version,
            "cvxpy_version": self.cvxpy_version, "value": self.value, "matrices": self.matrices,
            "eig_check": self.eig_check, "verdict": self.verdict, "reason": self.reason,
            "details": self.details,
        })


# --------------------------------------------------------------------------- solving


def _solver_version(name: str) -> str | None:
    mod = _SOLVER_MODULES.get(name.upper(), name.lower())
    try:
        return str(importlib.import_module(mod).__version__)
    except Exception:  # noqa: BLE001 - a version we cannot read is recorded as unknown
        try:
            return importlib.metadata.version(mod)
        except Exception:  # noqa: BLE001
            return None


def solve(problem: cp.Problem, *, solvers: Sequence[str] = DEFAULT_SOLVERS, **solver_kwargs: Any) -> SolveOutcome:
    """Solve a cvxpy problem with each solver in turn until one gives a definite answer; never raise for solver trouble.

    Parameters
    ----------
    problem : cvxpy.Problem
        The problem (its variables hold the final answer's values on return).
    solvers : sequence of str
        Solver names in the order to try (default Clarabel, then SCS). Solvers not in
        ``cvxpy.installed_solvers()`` are skipped and recorded as such.
    **solver_kwargs
        Passed to ``problem.solve``.

    Returns
    -------
    SolveOutcome
        The final answer: the first attempt with status ``optimal`` or a definite status
        (``infeasible``, ``unbounded``), where the search stops; if none, the first other status
        (``optimal_inaccurate``, ``infeasible_inaccurate``, ...); if every solver raised,
        ``"solver_error"``. The variables of ``problem`` are set to that attempt's values.

    Notes
    -----
    A ``cvxpy.error.SolverError`` (and ``ArithmeticError``/``RuntimeError`` raised from inside a
    solver) is caught and recorded in ``attempts``; the next solver is tried. Modelling errors
    (e.g. ``cvxpy.error.DCPError``) are programming errors and do raise.
    """
    installed = tuple(cp.installed_solvers())
    attempts: list[dict[str, Any]] = []
    answers: list[tuple[dict[str, Any], dict[int, Any], float | None]] = []
    for name in solvers:
        version = _solver_version(name)
        rec: dict[str, Any] = {"solver": name, "version": version}
        if name.upper() not in installed:
            rec["status"] = "not_installed"
            attempts.append(rec)
            continue
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                problem.solve(solver=name, **solver_kwargs)
        except (cp.error.SolverError, ArithmeticError, RuntimeError) as exc:
            rec["status"] = "solver_error"
            rec["error"] = f"{type(exc).__name__}: {exc}"
            attempts.append(rec)
            continue
        status = str(problem.status)
        rec["status"] = status
        if caught:
            rec["warnings"] = [str(w.message) for w in caught]
        attempts.append(rec)
        values = {id(v): (None if v.value is None else np.array(v.value, dtype=float)) for v in problem.variables()}
        value = problem.value if status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) else None
        value = None if value is None or not np.isfinite(value) else float(value)
        answers.append((rec, values, value))
        # a definite answer (optimal, or infeasible/unbounded with the solver's certificate) ends the
        # search; the fallback solver is for errors and inaccurate answers (running SCS after a clean
        # Clarabel "infeasible" would only cost time: its answer cannot overturn the certificate)
        if status == cp.OPTIMAL or status in _DEFINITE:
            break

    def pick() -> tuple[dict[str, Any], dict[int, Any], float | None] | None:
        for pred in (lambda s: s == cp.OPTIMAL, lambda s: s in _DEFINITE, lambda s: True):
            for a in answers:
                if pred(a[0]["status"]):
                    return a
        return None

    final = pick()
    if final is None:
        last = attempts[-1] if attempts else {"solver": None, "version": None}
        for v in problem.variables():
            v.value = None
        return SolveOutcome("solver_error", last["solver"], last["version"], cp.__version__, None,
                            tuple(attempts), installed)
    rec, values, value = final
    for v in problem.variables():
        val = values.get(id(v))
        # Assign through the private slot: the public setter would reject a matrix that is
        # symmetric only to round-off, and we want exactly what the solver returned.
        v._value = val  # noqa: SLF001
    return SolveOutcome(rec["status"], rec["solver"], rec["version"], cp.__version__, value, tuple(attempts), installed)


def _failure_reason(out: SolveOutcome) -> str:
    parts = [f"{a['solver']}: {a.get('error', a['status'])}" for a in out.attempts]
    return "; ".join(parts) if parts else "no solver tried"


def _result(out: SolveOutcome, value: float | None, matrices: dict[str, np.ndarray], eig_check: dict[str, Any],
            verdict: str, reason: str, details: dict[str, Any] | None = None) -> LMIResult:
    d = {"attempts": list(out.attempts), "installed_solvers": list(out.installed_solvers)}
    d.update(details or {})
    return LMIResult(out.status, out.solver, out.solver_version, out.cvxpy_version, value, matrices, eig_check,
                     verdict, reason, d)


def _sym(M: np.ndarray) -> np.ndarray:
    return 0.5 * (M + M.T)


def _as_square(A: Any, what: str) -> np.ndarray:
    A = np.asarray(A, dtype=float)
    if A.ndim != 2 or A.shape[0] != A.shape[1] or A.shape[0] == 0:
        raise ValueError(f"{what} must be a non-empty square matrix; got shape {A.shape}")
    if not np.all(np.isfinite(A)):
        raise ValueError(f"{what} must be finite; got {A!r}")
    return A


def _as_list(A_or_list: Any) -> list[np.ndarray]:
    if isinstance(A_or_list, (list, tuple)):
        As = [_as_square(A, f"A[{i}]") for i, A in enumerate(A_or_list)]
    else:
        arr = np.asarray(A_or_list, dtype=float)
        As = [_as_square(a, f"A[{i}]") for i, a in enumerate(arr)] if arr.ndim == 3 else [_as_square(arr, "A")]
    if not As:
        raise ValueError("need at least one matrix A; got an empty list")
    n = As[0].shape[0]
    if any(A.shape != (n, n) for A in As):
        raise ValueError(f"all matrices must be {n}x{n}; got shapes {[A.shape for A in As]}")
    return As


# --------------------------------------------------------------------------- PD margin


def positive_definite_margin(Q: Any, *, margin: float = 1e-6, agree_rtol: float = 1e-6,
                             solvers: Sequence[str] = DEFAULT_SOLVERS) -> LMIResult:
    """The positive-definiteness margin of ``sym(Q)``: the largest ``t`` with ``sym(Q) - t I >= 0``.

    Solves the SDP ``maximise t s.t. sym(Q) - t I >> 0`` with ``sym(Q) = (Q + Q^T)/2`` (only the
    symmetric part enters the quadratic form ``E^T Q E``; the paper's Q of (30) is not
    symmetric). Its exact answer is ``lambda_min(sym(Q))``.

    Parameters
    ----------
    Q : array_like, (n, n)
        The matrix (need not be symmetric).
    margin : float
        The margin a ``holds`` verdict requires: ``t > margin`` and ``lambda_min > margin``.
    agree_rtol : float
        Solver and numpy must agree: ``|t - lambda_min| <= agree_rtol * max(1, ||sym(Q)||_2)``.
    solvers : sequence of str
        As in :func:`solve`.

    Returns
    -------
    LMIResult
        ``value`` = t from the solver; ``matrices`` = ``{"symQ": sym(Q)}``; ``eig_check`` has
        ``lambda_min``, ``eigenvector`` (of lambda_min), ``vQv`` (``v^T Q v`` computed from Q
        directly), ``margin``, ``agree_tol``, ``agrees``, ``passed``.

        Verdict ``holds`` iff the solver says optimal, ``t > margin``, ``lambda_min > margin`` and
        the two agree within ``agree_tol``. ``fails`` iff the solver says optimal, ``t <= margin``
        and numpy confirms ``lambda_min <= 0``; the eigenvector is the counterexample direction
        (``E^T Q E = lambda_min |E|^2 <= 0`` along it). Otherwise ``inconclusive`` with the reason.
    """
    Q = _as_square(Q, "Q")
    S = _sym(Q)
    n = S.shape[0]
    w, V = np.linalg.eigh(S)
    lam, v = float(w[0]), V[:, 0]
    scale = max(1.0, float(np.max(np.abs(w))))
    agree_tol = agree_rtol * scale

    t = cp.Variable(name="t")
    prob = cp.Problem(cp.Maximize(t), [S - t * np.eye(n) >> 0])
    out = solve(prob, solvers=solvers)
    tval = out.value if out.optimal else None
    agrees = tval is not None and abs(tval - lam) <= agree_tol
    passed = bool(out.optimal and agrees and tval > margin and lam > margin)
    eig = {"lambda_min": lam, "eigenvalues": w, "eigenvector": v, "vQv": float(v @ Q @ v), "margin": margin,
           "agree_tol": agree_tol, "agrees": bool(agrees), "passed": passed}
    mats = {"symQ": S}
    if passed:
        return _result(out, tval, mats, eig, HOLDS,
                       f"sym(Q) is positive definite: solver t = {tval:.6g}, numpy lambda_min = {lam:.6g} "
                       f"> margin {margin:g} (agree within {agree_tol:.1e}); solver {out.solver} optimal")
    if out.optimal and tval is not None and tval <= margin and lam <= 0.0:
        return _result(out, tval, mats, eig, FAILS,
                       f"sym(Q) is not positive definite: lambda_min = {lam:.6g} <= 0 (solver t = {tval:.6g}); "
                       f"along v = {np.array2string(v, precision=4)} the form E^T Q E = {v @ Q @ v:.3g} |E|^2")
    if not out.optimal:
        why = f"solver did not report optimal ({_failure_reason(out)})"
    elif not agrees:
        why = f"solver t = {tval:.6g} and numpy lambda_min = {lam:.6g} disagree by more than {agree_tol:.1e}"
    else:
        why = f"lambda_min = {lam:.6g} is in (0, margin = {margin:g}]: positive but not by the required margin"
    return _result(out, tval, mats, eig, INCONCLUSIVE, why + f"; numpy lambda_min(sym Q) = {lam:.6g}")


# --------------------------------------------------------------------------- decay rate


def _spectral(As: list[np.ndarray]) -> dict[str, Any]:
    """Numpy eigenvalues of each A: the rigorous upper bound min_i(-max Re lambda(A_i)) on any rate."""
    worst = None
    per = []
    for i, A in enumerate(As):
        lam, vec = np.linalg.eig(A)
        k = int(np.argmax(lam.real))
        per.append(float(-lam[k].real))
        if worst is None or -lam[k].real < worst[0]:
            worst = (float(-lam[k].real), i, complex(lam[k]), vec[:, k])
    return {"bound": worst[0], "index": worst[1], "eigenvalue": worst[2], "eigenvector": worst[3], "per_matrix": per}


class _RateProblem:
    """Feasibility SDP: I <= P <= kappa I, sym(A_i^T P + P A_i + 2 alpha P) <= 0; minimise kappa (cond P).

    ``alpha`` is a cvxpy ``Parameter``: the problem is built once per set of
    matrices and cvxpy canonicalises it once (its DPP cache), so each rate of
    a bisection costs the solver's time only (without it, cvxpy's set-up
    was repeated at every rate).
    """

    def __init__(self, As: list[np.ndarray]):
        n = As[0].shape[0]
        self.P = cp.Variable((n, n), symmetric=True, name="P")
        kappa = cp.Variable(name="kappa")
        self.alpha = cp.Parameter(name="alpha")
        I = np.eye(n)
        cons = [self.P >> I, self.P << kappa * I]
        for A in As:
            M = A.T @ self.P + self.P @ A + 2.0 * self.alpha * self.P
            cons.append(0.5 * (M + M.T) << 0)
        self.problem = cp.Problem(cp.Minimize(kappa), cons)

    def at(self, alpha: float) -> tuple[cp.Problem, cp.Variable]:
        """The problem for rate ``alpha`` and its variable P."""
        self.alpha.value = float(alpha)
        return self.problem, self.P


def _check_certificate(As: list[np.ndarray], alpha: float, P: np.ndarray, margin: float) -> dict[str, Any]:
    """Independent numpy check of a rate certificate P (the certified rate is derived, not assumed)."""
    P = _sym(np.asarray(P, dtype=float))
    wP = np.linalg.eigvalsh(P)
    pmin, pmax = float(wP[0]), float(wP[-1])
    lmax = [float(np.linalg.eigvalsh(_sym(A.T @ P + P @ A + 2.0 * alpha * P))[-1]) for A in As]
    # Accept solver round-off up to 2*margin*lambda_min(P): then P proves a rate >= alpha - margin (see below).
    bound = 2.0 * margin * pmin if pmin > 0 else 0.0
    worst = max(lmax)
    passed = bool(pmin > 0.0 and worst <= bound)
    # V' = x^T(A^T P + P A)x <= -2 alpha V + max(lmax,0)|x|^2 <= -(2 alpha - max(lmax,0)/pmin) V:
    certified = alpha - max(worst, 0.0) / (2.0 * pmin) if pmin > 0 else -math.inf
    return {"alpha": alpha, "P_eig_min": pmin, "P_eig_max": pmax, "P_cond": pmax / pmin if pmin > 0 else math.inf,
            "lyapunov_eig_max": lmax, "bound": bound, "margin": margin, "alpha_certified": certified,
            "passed": passed}


def _infeasibility_certificate(As: list[np.ndarray], alpha: float, solvers: Sequence[str]) -> dict[str, Any]:
    """Dual (Farkas) certificate that no P > 0 satisfies the rate LMIs, checked with numpy.

    If Z_i >= 0 and W = sum_i sym(A_i Z_i + Z_i A_i^T + 2 alpha Z_i), then for every P with
    A_i^T P + P A_i + 2 alpha P <= 0: tr(W P) = sum_i tr(Z_i (A_i^T P + P A_i + 2 alpha P)) <= 0.
    Writing W = W+ - W-, for I <= P <= kappa I: tr(W P) >= tr(W+) - kappa tr(W-). So the LMIs have
    no solution with cond(P) < kappa_ruled_out = tr(W+)/tr(W-) (infinite if W >= 0, W != 0). The
    Z_i are projected onto the PSD cone and W recomputed in numpy, so only round-off is trusted.
    """
    n = As[0].shape[0]
    Zs = [cp.Variable((n, n), symmetric=True, name=f"Z{i}") for i in range(len(As))]
    W = sum(A @ Z + Z @ A.T + 2.0 * alpha * Z for A, Z in zip(As, Zs))
    W = 0.5 * (W + W.T)
    cons = [Z >> 0 for Z in Zs] + [sum(cp.trace(Z) for Z in Zs) == 1, W >> 0]
    out = solve(cp.Problem(cp.Maximize(cp.trace(W)), cons), solvers=solvers)
    res: dict[str, Any] = {"status": out.status, "solver": out.solver, "solver_version": out.solver_version,
                           "passed": False, "kappa_ruled_out": 0.0}
    if out.status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) or any(Z.value is None for Z in Zs):
        return res
    Zn = []
    for Z in Zs:
        w, V = np.linalg.eigh(_sym(np.asarray(Z.value, dtype=float)))
        Zn.append((V * np.clip(w, 0.0, None)) @ V.T)
    Wn = _sym(sum(A @ Z + Z @ A.T + 2.0 * alpha * Z for A, Z in zip(As, Zn)))
    ww = np.linalg.eigvalsh(Wn)
    pos, neg = float(ww[ww > 0].sum()) + 0.0, float(-ww[ww < 0].sum()) + 0.0
    kappa = math.inf if neg == 0.0 and pos > 0 else (pos / neg if neg > 0 else 0.0)
    res.update({"W_eigenvalues": ww, "trace_W_plus": pos, "trace_W_minus": neg, "kappa_ruled_out": kappa,
                "passed": bool(kappa > KAPPA_MEANINGFUL), "Z": Zn})
    return res


def _rate_attempt(As: list[np.ndarray], alpha: float, margin: float, solvers: Sequence[str],
                  problem: _RateProblem | None = None
                  ) -> tuple[SolveOutcome, np.ndarray | None, dict[str, Any]]:
    """Solve the rate SDP at ``alpha`` (on ``problem``, built for ``As``, when given) and check its P with numpy."""
    prob, P = (problem or _RateProblem(As)).at(alpha)
    out = solve(prob, solvers=solvers)
    if P.value is None or out.status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE):
        return out, None, {"alpha": alpha, "passed": False, "margin": margin}
    Pv = _sym(np.asarray(P.value, dtype=float))
    chk = _check_certificate(As, alpha, Pv, margin)
    chk["passed"] = bool(chk["passed"] and out.optimal)
    return out, Pv, chk


def certify_rate(A_or_list: Any, alpha: float, *, margin: float = 1e-7,
                 solvers: Sequence[str] = DEFAULT_SOLVERS) -> LMIResult:
    """One feasibility check: is there P > 0 with ``A_i^T P + P A_i + 2 alpha P <= 0`` for every A_i?

    Such a P makes ``V = x^T P x`` decay as ``V' <= -2 alpha V`` along every ``x' = A_i x``
    (and along any switching/convex combination of them).

    Parameters
    ----------
    A_or_list : array_like (n, n), or list of them, or array (m, n, n)
        The matrix, or the matrices that must share one P.
    alpha : float
        The rate to certify.
    margin : float
        Rate margin of the numpy check. It accepts solver round-off
        ``lambda_max(A_i^T P + P A_i + 2 alpha P) <= 2 * margin * lambda_min(P)``, which is exactly
        what is needed for P to prove the rate ``alpha_certified = alpha - max(lambda_max, 0) /
        (2 lambda_min(P)) >= alpha - margin`` (since ``V' <= -2 alpha V + lambda_max |x|^2`` and
        ``|x|^2 <= V / lambda_min(P)``); ``alpha_certified`` is reported in ``eig_check``.
    solvers : sequence of str
        As in :func:`solve`.

    Returns
    -------
    LMIResult
        ``value`` = alpha when it holds, else None; ``matrices["P"]`` = the certificate (normalised
        ``P >= I``, condition number minimised).

        ``holds`` iff the solver says optimal and the numpy check passes (``lambda_min(P) > 0`` and
        the bound above). ``fails`` iff (a) numpy shows some A_i has an eigenvalue with
        ``Re lambda > -alpha`` (then no P of any kind exists: along that eigenvector V decays at
        most at rate ``-2 Re lambda``), or (b) the solver reports infeasible and a dual
        certificate, checked with numpy, rules out every P with ``cond(P) <= 1e8``.
        Otherwise ``inconclusive`` with the reason.
    """
    As = _as_list(A_or_list)
    alpha = float(alpha)
    spec = _spectral(As)
    out, P, chk = _rate_attempt(As, alpha, margin, solvers)
    details = {"spectral_bound": spec["bound"], "spectral_bound_per_matrix": spec["per_matrix"]}
    mats = {} if P is None else {"P": P}
    if chk["passed"]:
        return _result(out, alpha, mats, chk, HOLDS,
                       f"P certifies V' <= -2*{alpha:g} V for all {len(As)} matrices: lambda_min(P) = "
                       f"{chk['P_eig_min']:.4g} > 0, max eig of A^T P + P A + 2 alpha P = "
                       f"{max(chk['lyapunov_eig_max']):.3g} <= {chk['bound']:.1e}; solver {out.solver} optimal",
                       details)
    return _no_certificate(As, alpha, out, P, chk, spec, solvers, details)


def _no_certificate(As, alpha, out, P, chk, spec, solvers, details) -> LMIResult:
    mats = {} if P is None else {"P": P}
    if spec["bound"] < alpha:
        lam = spec["eigenvalue"]
        chk = dict(chk, counterexample={"matrix_index": spec["index"], "eigenvalue": lam,
                                        "eigenvector": spec["eigenvector"]})
        return _result(out, None, mats, chk, FAILS,
                       f"no P exists for rate {alpha:g}: A[{spec['index']}] has eigenvalue {lam:.6g} with "
                       f"Re = {lam.real:.6g} > -alpha (numpy eigvals); solver status {out.status}", details)
    if out.status == cp.INFEASIBLE:
        cert = _infeasibility_certificate(As, alpha, solvers)
        details = dict(details, infeasibility_certificate=cert)
        mats = dict(mats, **{f"Z{i}": Z for i, Z in enumerate(cert.get("Z", []))})
        chk = dict(chk, infeasibility_check={k: v for k, v in cert.items() if k != "Z"})
        if cert["passed"]:
            return _result(out, None, mats, chk, FAILS,
                           f"solver {out.solver} reports infeasible for rate {alpha:g}; the dual certificate "
                           f"(checked with numpy) rules out every P with cond(P) <= {cert['kappa_ruled_out']:.3g}",
                           details)
        return _result(out, None, mats, chk, INCONCLUSIVE,
                       f"solver {out.solver} reports infeasible for rate {alpha:g} but its dual certificate did "
                       f"not pass the numpy check (rules out only cond(P) <= {cert['kappa_ruled_out']:.3g}): "
                       f"near the feasibility boundary", details)
    if out.optimal:
        why = (f"solver {out.solver} optimal but the numpy check failed: lambda_min(P) = {chk['P_eig_min']:.3g}, "
               f"max eig of the Lyapunov matrix = {max(chk['lyapunov_eig_max']):.3g} > {chk['bound']:.1e}")
    else:
        why = f"no solver reported optimal ({_failure_reason(out)})"
    return _result(out, None, mats, chk, INCONCLUSIVE, why + f" at rate {alpha:g}", details)


def best_decay_rate(A_or_list: Any, *, alpha_max: float | None = None, tol: float = 1e-4, margin: float = 1e-7,
                    solvers: Sequence[str] = DEFAULT_SOLVERS, max_iter: int = 60) -> LMIResult:
    """The largest alpha with a common P > 0, ``A_i^T P + P A_i + 2 alpha P <= 0`` for all A_i, by bisection.

    Parameters
    ----------
    A_or_list : array_like (n, n), or list of them, or array (m, n, n)
        One matrix, or several that must share one P (a gridded/polytopic operating region).
    alpha_max : float, optional
        Upper end of the search. Default and cap: the numpy bound
        ``min_i(-max Re lambda(A_i))``, which no quadratic (indeed no) certificate can beat.
    tol : float
        Bisection stops when ``hi - lo < tol``; the returned rate is within ``tol`` of the largest
        rate the solver can certify (for one matrix: of ``-max Re lambda(A)``, unless P's
        conditioning makes the solver fail first; see ``details["gap"]``).
    margin : float
        As in :func:`certify_rate`.
    solvers : sequence of str
        As in :func:`solve`.
    max_iter : int
        Cap on bisection steps.

    Returns
    -------
    LMIResult
        ``value`` = the best certified alpha; ``matrices["P"]`` its certificate; ``eig_check`` the
        numpy check of that P (with ``alpha_certified``, the rate P proves with round-off
        accounted). ``details`` holds the bisection history, the numpy upper bound and the final
        bracket ``[lo, hi]``.

        Normalisation: ``P >= I`` with ``P <= kappa I`` and ``kappa`` minimised. The LMIs are
        homogeneous in P, so ``P >= I`` loses nothing, keeps ``lambda_min(P) >= 1`` well away from 0
        (so the numpy test ``P > 0`` is meaningful and the slack converts to a rate loss of at most
        ``lambda_max / 2``), and minimising kappa returns the best-conditioned certificate.
        (``trace P = 1, P >= eps I`` would instead let the small eigenvalues sink to eps, where the
        numpy ``P > 0`` test is at the mercy of the solver tolerance.)

        ``holds`` iff a rate ``alpha > 0`` was certified (solver optimal + numpy check).
        ``fails`` iff numpy shows some A_i has an eigenvalue with ``Re >= 0`` (no decay rate
        at all), or no positive rate could be certified and the solver's infeasibility at the
        smallest rate tried is confirmed by a numpy-checked dual certificate (no common quadratic
        Lyapunov function). Otherwise ``inconclusive``.
    """
    As = _as_list(A_or_list)
    spec = _spectral(As)
    details: dict[str, Any] = {"spectral_bound": spec["bound"], "spectral_bound_per_matrix": spec["per_matrix"],
                               "tol": tol}
    if spec["bound"] <= 0.0:
        lam = spec["eigenvalue"]
        out = SolveOutcome("not_solved", None, None, cp.__version__, None, (), tuple(cp.installed_solvers()))
        chk = {"passed": False, "counterexample": {"matrix_index": spec["index"], "eigenvalue": lam,
                                                   "eigenvector": spec["eigenvector"]}}
        return _result(out, None, {}, chk, FAILS,
                       f"no certificate of any decay rate: A[{spec['index']}] has eigenvalue {lam:.6g} with "
                       f"Re = {lam.real:.6g} >= 0 (numpy eigvals); no SDP needed", details)
    hi = spec["bound"] if alpha_max is None else min(float(alpha_max), spec["bound"])
    lo = 0.0
    best: tuple[SolveOutcome, np.ndarray, dict[str, Any]] | None = None
    last_fail: tuple[float, SolveOutcome, np.ndarray | None, dict[str, Any]] | None = None
    history = []
    problem = _RateProblem(As)  # one canonicalisation for the whole bisection

    def attempt(a: float) -> bool:
        nonlocal best, last_fail
        # bisection probes use the first solver only: a probe it cannot answer cleanly counts as
        # not certified (the result stays a certified lower bound) instead of a slow fallback run
        # near the feasibility boundary (where SCS is slowest)
        out, P, chk = _rate_attempt(As, a, margin, tuple(solvers)[:1], problem)
        history.append({"alpha": a, "status": out.status, "solver": out.solver, "passed": chk["passed"]})
        if chk["passed"]:
            best = (out, P, chk)
            return True
        last_fail = (a, out, P, chk)
        return False

    if attempt(hi):  # the bound itself (feasible when the slowest modes are non-defective)
        lo = hi
    else:
        for _ in range(max_iter):
            if hi - lo < tol:
                break
            mid = 0.5 * (lo + hi)
            if attempt(mid):
                lo = mid
            else:
                hi = mid
    details.update({"bisection": history, "lo": lo, "hi": hi, "gap": hi - lo,
                    "gap_to_spectral_bound": spec["bound"] - lo})
    if best is not None:
        out, P, chk = best
        return _result(out, lo, {"P": P}, chk, HOLDS,
                       f"best certified decay rate alpha = {lo:.6g} (V' <= -2 alpha V; numpy bound "
                       f"{spec['bound']:.6g}, bracket [{lo:.6g}, {hi:.6g}]); P checked with numpy: "
                       f"lambda_min(P) = {chk['P_eig_min']:.4g}, cond(P) = {chk['P_cond']:.3g}, rate proved "
                       f"with round-off = {chk['alpha_certified']:.6g}; solver {out.solver} optimal", details)
    a, out, P, chk = last_fail
    if len(tuple(solvers)) > 1:  # nothing certified: the smallest rate again, now with every solver in turn
        out, P, chk = _rate_attempt(As, a, margin, solvers, problem)
        if out.optimal and chk["passed"]:
            return _result(out, a, {"P": P}, chk, HOLDS,
                           f"decay rate alpha = {a:.6g} certified by the fallback solver {out.solver}; P checked "
                           f"with numpy: lambda_min(P) = {chk['P_eig_min']:.4g}", details)
    res = _no_certificate(As, a, out, P, chk, spec, solvers, details)
    return LMIResult(res.status, res.solver, res.solver_version, res.cvxpy_version, None, res.matrices,
                     res.eig_check, res.verdict,
                     f"no positive decay rate certified (smallest rate tried {a:.3g}): " + res.reason, res.details)

"""Tests of the LMI layer of the proof audit; every case has a known answer, derived beside it.

Solver tolerance: Clarabel's default feasibility/optimality tolerances are 1e-8 (relative), so an
optimal value is compared with the exact one to 1e-6 (absolute, for O(1) data) unless stated.
"""

from __future__ import annotations

import json
import re

import cvxpy as cp
import numpy as np
import pytest

from kkv_analysis.audit import lmi
from kkv_analysis.audit.items import FAILS, HOLDS, INCONCLUSIVE

SOLVER_TOL = 1e-6


def paper_Q(k0: float, k: float) -> np.ndarray:
    """Q of (30): [[0, -I3], [k_xi0 I3, k_xi I3]], built with numpy.kron."""
    return np.kron(np.array([[0.0, -1.0], [k0, k]]), np.eye(3))


# --------------------------------------------------------------------------- PD margin


def test_pd_margin_of_symmetric_pd_matrix_is_its_smallest_eigenvalue():
    # [[2, 1], [1, 3]]: eigenvalues (5 -+ sqrt(1 + 4)) / 2, so lambda_min = (5 - sqrt 5) / 2 = 1.381966...
    Q = np.array([[2.0, 1.0], [1.0, 3.0]])
    r = lmi.positive_definite_margin(Q)
    assert r.verdict == HOLDS and r.status == "optimal"
    assert r.value == pytest.approx((5 - np.sqrt(5)) / 2, abs=SOLVER_TOL)
    assert r.eig_check["lambda_min"] == pytest.approx((5 - np.sqrt(5)) / 2, abs=1e-12)
    assert r.eig_check["passed"] and r.eig_check["agrees"]


def test_pd_margin_of_non_symmetric_q_uses_its_symmetric_part():
    # Q = [[2, 4], [-2, 3]]: sym(Q) = [[2, 1], [1, 3]] (off-diagonal (4 - 2)/2 = 1): same answer as above,
    # although Q itself has the eigenvalues of [[2,4],[-2,3]] (5/2 +- i sqrt(31)/2), which are not what counts.
    Q = np.array([[2.0, 4.0], [-2.0, 3.0]])
    r = lmi.positive_definite_margin(Q)
    assert r.verdict == HOLDS
    assert r.value == pytest.approx((5 - np.sqrt(5)) / 2, abs=SOLVER_TOL)
    np.testing.assert_allclose(r.matrices["symQ"], [[2.0, 1.0], [1.0, 3.0]])


def test_paper_Q_with_k0_equal_1_is_not_positive_definite():
    # k_xi0 = 1, k_xi = 5: sym(Q) = [[0, (k0 - 1)/2 I], [(k0 - 1)/2 I, k I]] = [[0, 0], [0, 5 I]],
    # eigenvalues {0 (x3), 5 (x3)}: lambda_min = 0 exactly, so 2 lambda_min(Q) in (68) is 0: no decay from e_0.
    r = lmi.positive_definite_margin(paper_Q(1.0, 5.0))
    assert r.verdict != HOLDS
    assert r.verdict == FAILS
    assert r.eig_check["lambda_min"] == pytest.approx(0.0, abs=1e-12)
    assert r.value == pytest.approx(0.0, abs=SOLVER_TOL)
    v = np.asarray(r.eig_check["eigenvector"])  # counterexample direction: E = (e_0, 0)
    assert np.linalg.norm(v[3:]) == pytest.approx(0.0, abs=1e-12)


def test_paper_Q_with_k0_equal_2_is_indefinite():
    # sym(Q) = kron([[0, b], [b, k]], I3) with b = (k0 - 1)/2. The 2x2 block has eigenvalues
    # (k -+ sqrt(k^2 + 4 b^2)) / 2 = (k -+ sqrt(k^2 + (k0 - 1)^2)) / 2; for k0 = 2, k = 5:
    # lambda_min = (5 - sqrt 26) / 2 = -0.0495097568 < 0 (product of the block's eigenvalues = -b^2 < 0).
    k0, k = 2.0, 5.0
    lam = (k - np.sqrt(k**2 + (k0 - 1) ** 2)) / 2
    r = lmi.positive_definite_margin(paper_Q(k0, k))
    assert r.verdict == FAILS
    assert r.eig_check["lambda_min"] == pytest.approx(lam, abs=1e-12)
    assert r.value == pytest.approx(lam, abs=SOLVER_TOL)
    # the reported eigenvector really is a direction with E^T Q E < 0 (computed from the non-symmetric Q)
    v = np.asarray(r.eig_check["eigenvector"])
    assert v @ paper_Q(k0, k) @ v == pytest.approx(lam, abs=1e-12)
    assert "-0.0495" in r.reason


# --------------------------------------------------------------------------- decay rate


def test_best_decay_rate_of_diagonal_hurwitz_matrix():
    # diag(-1, -3): P = I gives A^T P + P A + 2 alpha P = diag(2 alpha - 2, 2 alpha - 6) <= 0 iff alpha <= 1,
    # and no P does better (alpha <= -max Re lambda = 1 along the eigenvector e_1).
    r = lmi.best_decay_rate(np.diag([-1.0, -3.0]), tol=1e-4)
    assert r.verdict == HOLDS and r.status == "optimal"
    assert 1.0 - 1e-4 <= r.value <= 1.0 + 1e-9
    assert r.eig_check["passed"] and r.eig_check["P_eig_min"] > 0
    assert max(r.eig_check["lyapunov_eig_max"]) <= r.eig_check["bound"]
    assert r.eig_check["alpha_certified"] >= r.value - 1e-7  # margin 1e-7


def test_best_decay_rate_of_non_normal_hurwitz_matrix():
    # A = [[-1, 10], [0, -2]]: -max Re lambda = 1, and it is attained: for alpha = 1 write A + I = [[0, 10], [0, -1]],
    # P = [[p, q], [q, r]]; (A+I)^T P + P (A+I) = [[0, 10p - q], [10p - q, 2(10q - r)]] <= 0 iff q = 10 p and
    # r >= 100 p, with P > 0 iff r > 100 p. So alpha = 1 is feasible, but only with cond(P) >~ 400 (vs 1 for a
    # normal matrix). The tolerance on alpha is the bisection tol.
    r = lmi.best_decay_rate(np.array([[-1.0, 10.0], [0.0, -2.0]]), tol=1e-4)
    assert r.verdict == HOLDS
    assert 1.0 - 1e-4 <= r.value <= 1.0 + 1e-9
    assert r.eig_check["P_cond"] > 100
    assert r.eig_check["alpha_certified"] >= r.value - 1e-7


def test_best_decay_rate_of_jordan_block_approaches_but_never_reaches_the_bound():
    # A = [[-1, 1], [0, -1]] (defective): with P = diag(1, s), A^T P + P A + 2 alpha P =
    # [[2 alpha - 2, 1], [1, s (2 alpha - 2)]], NSD iff s (2 - 2 alpha)^2 >= 1: feasible for every alpha < 1
    # (s >= 1/(4 (1 - alpha)^2)) but not at alpha = 1. So the supremum 1 is not attained: the bisection
    # approaches it to tol while cond(P) grows like 1/(1 - alpha)^2.
    tol = 1e-3
    r = lmi.best_decay_rate(np.array([[-1.0, 1.0], [0.0, -1.0]]), tol=tol)
    assert r.verdict == HOLDS
    assert 1.0 - tol <= r.value < 1.0
    assert r.details["hi"] - r.details["lo"] < tol
    # the diagonal family above needs cond(P) = 1/(4 (1 - alpha)^2); the best-conditioned P the solver returns is
    # observed to be of that order; assert only the weaker growth cond(P) > 1/(1 - alpha)
    assert r.eig_check["P_cond"] > 1.0 / (1.0 - r.value)
    assert len(r.details["bisection"]) > 3  # the bisection really ran (the bound itself failed)
    assert not r.details["bisection"][0]["passed"]


@pytest.mark.parametrize("A, eig", [
    (np.array([[1.0, 0.0], [0.0, -1.0]]), 1.0),  # unstable: eigenvalue +1
    (np.array([[0.0, 1.0], [-1.0, 0.0]]), 0.0),  # marginal: eigenvalues +-i, Re = 0 (no decay)
])
def test_best_decay_rate_of_non_hurwitz_matrix_fails(A, eig):
    r = lmi.best_decay_rate(A)
    assert r.verdict == FAILS
    assert r.value is None
    assert "no certificate of any decay rate" in r.reason
    assert r.eig_check["counterexample"]["eigenvalue"].real == pytest.approx(eig)


def test_common_P_for_two_diagonal_matrices_gives_the_smaller_rate():
    # diag(-1, -3) and diag(-2, -0.5): P = I works for both with alpha <= min(1, 0.5) = 0.5, and no common P can
    # beat the slower one (alpha <= -max Re lambda(A2) = 0.5).
    r = lmi.best_decay_rate([np.diag([-1.0, -3.0]), np.diag([-2.0, -0.5])], tol=1e-4)
    assert r.verdict == HOLDS
    assert 0.5 - 1e-4 <= r.value <= 0.5 + 1e-9
    assert len(r.eig_check["lyapunov_eig_max"]) == 2


def test_common_P_can_be_slower_than_each_matrix():
    # A1 = [[-1, 1], [0, -1]], A2 = A1^T: each alone has rate -> 1 (Jordan block). A common P: by the swap
    # symmetry S A1 S = A2 one may take P = [[1, q], [q, 1]]; with beta = 2 - 2 alpha,
    # A1^T P + P A1 + 2 alpha P = [[-beta, 1 - beta q], [1 - beta q, 2q - beta]], whose determinant
    # beta^2 (1 - q^2) - 1 >= 0 needs beta >= 1 / sqrt(1 - q^2) >= 1: best q = 0 (P = I), alpha = 1/2.
    A1 = np.array([[-1.0, 1.0], [0.0, -1.0]])
    r = lmi.best_decay_rate([A1, A1.T], tol=1e-4)
    assert r.verdict == HOLDS
    assert 0.5 - 1e-4 <= r.value <= 0.5 + 1e-4


def test_no_common_quadratic_lyapunov_function_fails():
    # A1 = [[-1, 3], [0, -1]], A2 = A1^T, both Hurwitz. For 2x2 Hurwitz pairs a common quadratic Lyapunov
    # function exists iff A1 A2 and A1 A2^{-1} have no negative real eigenvalue (Shorten & Narendra).
    # A1 A2^{-1} = [[1 - a^2, -a], [a, 1]] has det 1 and trace 2 - a^2 = -7 for a = 3, so both eigenvalues are
    # real and negative: no common P, at any rate > 0. The verdict rests on a numpy-checked dual certificate.
    a = 3.0
    A1 = np.array([[-1.0, a], [0.0, -1.0]])
    r = lmi.best_decay_rate([A1, A1.T], tol=1e-3)
    assert r.verdict == FAILS
    assert r.status == "infeasible"
    chk = r.eig_check["infeasibility_check"]
    assert chk["passed"] and chk["kappa_ruled_out"] > 1e8
    # the same through certify_rate at a rate (0.1) that the spectral necessary condition allows (0.1 < 1)
    r = lmi.certify_rate([A1, A1.T], 0.1)
    assert r.verdict == FAILS and "dual certificate" in r.reason
    assert "counterexample" not in r.eig_check


# --------------------------------------------------------------------------- certify_rate


def test_false_rate_inequality_fails():
    # diag(-1, -1): x^T P x decays at exactly rate 2 (alpha = 1) for every P; alpha = 2 is impossible:
    # A^T P + P A + 4 P = 2 P > 0 for every P > 0. Solver: infeasible; numpy: Re lambda = -1 > -2.
    r = lmi.certify_rate(np.diag([-1.0, -1.0]), alpha=2.0)
    assert r.verdict == FAILS
    assert r.status == "infeasible"
    assert r.value is None


def test_true_rate_holds_and_false_common_rate_fails_by_spectral_bound():
    # diag(-1, -3) at alpha = 0.9 < 1: P = I certifies. At alpha = 2 together with diag(-3, -3): the first
    # matrix violates the necessary condition Re lambda <= -alpha (-1 > -2), so FAILS.
    assert lmi.certify_rate(np.diag([-1.0, -3.0]), 0.9).verdict == HOLDS
    r = lmi.certify_rate([np.diag([-3.0, -3.0]), np.diag([-1.0, -3.0])], 2.0)
    assert r.verdict == FAILS and r.eig_check["counterexample"]["matrix_index"] == 1


# --------------------------------------------------------------------------- solver trouble and records


def test_solver_failure_is_inconclusive_not_raised(monkeypatch):
    def broken(self, *args, **kwargs):
        raise cp.error.SolverError(f"simulated failure of {kwargs.get('solver')}")

    monkeypatch.setattr(cp.Problem, "solve", broken)
    for r in (lmi.positive_definite_margin(np.eye(2)),
              lmi.certify_rate(np.diag([-1.0, -3.0]), 0.5),
              lmi.best_decay_rate(np.diag([-1.0, -3.0]), tol=1e-2)):
        assert r.verdict == INCONCLUSIVE
        assert r.status == "solver_error"
        assert "simulated failure of CLARABEL" in r.reason and "simulated failure of SCS" in r.reason
        assert [a["solver"] for a in r.details["attempts"]] == ["CLARABEL", "SCS"]


def test_fallback_to_scs_when_clarabel_fails(monkeypatch):
    real = cp.Problem.solve

    def clarabel_broken(self, *args, **kwargs):
        if kwargs.get("solver") == "CLARABEL":
            raise cp.error.SolverError("simulated Clarabel failure")
        return real(self, *args, **kwargs)

    monkeypatch.setattr(cp.Problem, "solve", clarabel_broken)
    r = lmi.positive_definite_margin(np.diag([2.0, 3.0]))  # lambda_min = 2
    assert r.solver == "SCS"
    assert r.details["attempts"][0]["status"] == "solver_error"
    assert r.verdict in (HOLDS, INCONCLUSIVE)  # SCS (eps ~1e-4) may not meet the 1e-6 agreement: never a false FAILS
    if r.verdict == HOLDS:
        assert r.value == pytest.approx(2.0, abs=1e-5)


def test_optimal_inaccurate_does_not_count_as_optimal():
    out = lmi.SolveOutcome("optimal_inaccurate", "CLARABEL", "x", cp.__version__, 1.0)
    assert not out.optimal


def test_solver_and_versions_recorded_and_json():
    import clarabel

    r = lmi.best_decay_rate(np.diag([-1.0, -3.0]))
    assert r.solver == "CLARABEL"
    assert r.solver_version == clarabel.__version__
    assert r.cvxpy_version == cp.__version__
    assert "CLARABEL" in r.details["installed_solvers"]
    d = json.loads(json.dumps(r.to_dict()))
    assert d["verdict"] == HOLDS and isinstance(d["matrices"]["P"], list)
    rf = lmi.best_decay_rate(np.array([[1.0, 0.0], [0.0, -1.0]]))
    json.dumps(rf.to_dict())  # complex eigenvalues and vectors are JSON-able too


# --------------------------------------------------------------------------- cross-checks made to disagree


def _fake_solver(monkeypatch, *, value=None, P=None, status="optimal"):
    """Replace lmi.solve by a 'solver' that reports ``status`` with the given t value and/or P matrix."""

    def fake(problem, *, solvers=lmi.DEFAULT_SOLVERS, **kw):
        for v in problem.variables():
            if v.name() == "P":
                v._value = None if P is None else np.asarray(P, dtype=float)  # noqa: SLF001
            elif v.name() == "kappa" and P is not None:
                v._value = np.array(np.linalg.cond(P))  # noqa: SLF001
            elif v.name() == "t":
                v._value = None if value is None else np.array(value)  # noqa: SLF001
        return lmi.SolveOutcome(status, "FAKE", "0", cp.__version__, value,
                                ({"solver": "FAKE", "version": "0", "status": status},), ("FAKE",))

    monkeypatch.setattr(lmi, "solve", fake)


@pytest.mark.parametrize("offset, verdict", [(0.5, HOLDS), (2.0, INCONCLUSIVE), (-2.0, INCONCLUSIVE)])
def test_pd_margin_rejects_a_solver_value_that_numpy_contradicts(monkeypatch, offset, verdict):
    """sym(Q) = diag(2, 3): lambda_min = 2, agree_tol = 1e-6 * max(1, 3) = 3e-6 (the default agree_rtol).

    A fake 'optimal' t = 2 + offset * agree_tol: within the tolerance (0.5) it holds; beyond it on
    either side (2.0, -2.0) the solver and numpy disagree, which must never be 'holds'.
    """
    tol = 1e-6 * 3.0
    _fake_solver(monkeypatch, value=2.0 + offset * tol)
    r = lmi.positive_definite_margin(np.diag([2.0, 3.0]))
    assert r.verdict == verdict
    assert r.eig_check["lambda_min"] == pytest.approx(2.0, abs=1e-15)
    if verdict == INCONCLUSIVE:
        assert "disagree" in r.reason and not r.eig_check["agrees"]


def test_pd_margin_rejects_a_fake_optimal_value_for_an_indefinite_matrix(monkeypatch):
    """A solver claiming t = 1 for diag(-1, 3) (lambda_min = -1) is contradicted by numpy: not holds."""
    _fake_solver(monkeypatch, value=1.0)
    r = lmi.positive_definite_margin(np.diag([-1.0, 3.0]))
    assert r.verdict == INCONCLUSIVE and "disagree" in r.reason


def test_rate_certificate_rejects_a_fake_P_that_is_no_certificate(monkeypatch):
    """A = [[-1, 10], [0, -1]] (eigenvalues -1, -1; spectral bound 1), alpha = 0.5, fake P = I.

    A^T + A + 2 alpha I = [[-1, 10], [10, -1]] has eigenvalues -1 +- 10: the largest, 9, is far
    above the accepted round-off 2 margin lambda_min(P) = 2e-7, so P = I certifies nothing even
    though the fake solver says 'optimal' (and a real P for alpha = 0.5 < 1 exists).
    """
    A = np.array([[-1.0, 10.0], [0.0, -1.0]])
    _fake_solver(monkeypatch, P=np.eye(2))
    r = lmi.certify_rate(A, 0.5)
    assert r.verdict != HOLDS
    assert r.eig_check["passed"] is False
    assert max(r.eig_check["lyapunov_eig_max"]) == pytest.approx(9.0, abs=1e-12)


@pytest.mark.parametrize("side, holds", [(1 - 1e-3, True), (1 + 1e-3, False)])
def test_rate_certificate_round_off_bound_just_inside_and_outside(monkeypatch, side, holds):
    """A = -I (rate 1), P = I, alpha = 1 + margin * side.

    A^T P + P A + 2 alpha P = 2 (alpha - 1) I, so lambda_max = 2 margin side; the check accepts
    lambda_max <= 2 margin lambda_min(P) = 2 margin: side < 1 holds, side > 1 does not (and then
    alpha exceeds the spectral bound 1, so the verdict is 'fails').
    """
    margin = 1e-7
    _fake_solver(monkeypatch, P=np.eye(2))
    r = lmi.certify_rate(-np.eye(2), 1.0 + margin * side, margin=margin)
    assert (r.verdict == HOLDS) is holds
    assert r.eig_check["lyapunov_eig_max"][0] == pytest.approx(2 * margin * side, rel=1e-6)
    if holds:
        # the certified rate is derived from P, not assumed: alpha - lambda_max / (2 lambda_min(P)) = 1
        assert r.eig_check["alpha_certified"] == pytest.approx(1.0, abs=1e-12)
    else:
        assert r.verdict == FAILS


def test_rate_certificate_needs_optimal_status(monkeypatch):
    """A valid P (A = -I, alpha = 0.5, P = I) with status optimal_inaccurate is not 'holds'."""
    _fake_solver(monkeypatch, P=np.eye(2), status="optimal_inaccurate")
    r = lmi.certify_rate(-np.eye(2), 0.5)
    assert r.verdict != HOLDS


# --------------------------------------------------------------------------- solve(): which answer is final


def _scripted_solve(monkeypatch, script):
    """cp.Problem.solve replaced by a script: solver name -> (status, value of t) or an exception to raise."""

    def scripted(self, *args, solver=None, **kwargs):
        answer = script[solver]
        if isinstance(answer, Exception):
            raise answer
        status, t = answer
        for v in self.variables():
            v.value = t
        self._status, self._value = status, t  # what Problem.status / Problem.value report
        return t

    monkeypatch.setattr(cp.Problem, "solve", scripted)


def _one_variable_problem() -> tuple[cp.Problem, cp.Variable]:
    t = cp.Variable(name="t")
    return cp.Problem(cp.Maximize(t), [t <= 2.0]), t


@pytest.mark.parametrize("script, status, solver, value", [
    # an inaccurate first answer, then an optimal one: the optimal one is final, with its values
    ({"CLARABEL": ("optimal_inaccurate", 1.0), "SCS": ("optimal", 2.0)}, "optimal", "SCS", 2.0),
    # an inaccurate first answer, then a definite "infeasible": the definite one (no value)
    ({"CLARABEL": ("optimal_inaccurate", 1.0), "SCS": ("infeasible", None)}, "infeasible", "SCS", None),
    # two non-definite answers: the first one
    ({"CLARABEL": ("infeasible_inaccurate", None), "SCS": ("optimal_inaccurate", 3.0)},
     "infeasible_inaccurate", "CLARABEL", None),
    ({"CLARABEL": ("optimal_inaccurate", 1.5), "SCS": ("infeasible_inaccurate", None)},
     "optimal_inaccurate", "CLARABEL", 1.5),
])
def test_solve_picks_optimal_then_definite_then_the_first_answer(monkeypatch, script, status, solver, value):
    """The preference of solve()'s docstring, with each solver's answer scripted; the variables hold the final one."""
    _scripted_solve(monkeypatch, script)
    prob, t = _one_variable_problem()
    out = lmi.solve(prob)
    assert (out.status, out.solver, out.value) == (status, solver, value)
    assert (None if t.value is None else float(t.value)) == value
    assert [a["status"] for a in out.attempts] == [script["CLARABEL"][0], script["SCS"][0]]


def test_solve_stops_at_the_first_definite_answer(monkeypatch):
    _scripted_solve(monkeypatch, {"CLARABEL": ("infeasible", None), "SCS": ("optimal", 2.0)})
    out = lmi.solve(_one_variable_problem()[0])
    assert (out.status, out.solver) == ("infeasible", "CLARABEL")
    assert [a["solver"] for a in out.attempts] == ["CLARABEL"]


def test_solve_clears_the_variables_when_every_solver_fails(monkeypatch):
    """A value left from an earlier solve must not survive a solve in which every solver raised."""
    prob, t = _one_variable_problem()
    t.value = 5.0
    _scripted_solve(monkeypatch, {"CLARABEL": cp.error.SolverError("a"), "SCS": RuntimeError("b")})
    out = lmi.solve(prob)
    assert out.status == "solver_error" and out.value is None
    assert t.value is None
    assert out.solver == "SCS"  # the last one tried
    assert [a["error"] for a in out.attempts] == ["SolverError: a", "RuntimeError: b"]


def test_solve_records_a_solver_that_is_not_installed(monkeypatch):
    _scripted_solve(monkeypatch, {"CLARABEL": ("optimal", 2.0)})
    out = lmi.solve(_one_variable_problem()[0], solvers=("NO_SUCH_SOLVER", "CLARABEL"))
    assert out.attempts[0] == {"solver": "NO_SUCH_SOLVER", "version": None, "status": "not_installed"}
    assert (out.status, out.solver) == ("optimal", "CLARABEL")


# --------------------------------------------------------------------------- bad input


@pytest.mark.parametrize("Q, shape", [
    (np.ones((2, 3)), "(2, 3)"), (np.ones((3, 2)), "(3, 2)"), (np.ones(3), "(3,)"), (np.ones((0, 0)), "(0, 0)"),
    (np.ones((1, 2, 2)), "(1, 2, 2)"),
])
def test_a_matrix_that_is_not_square_is_a_named_error(Q, shape):
    with pytest.raises(ValueError, match="Q must be a non-empty square matrix; got shape " + re.escape(shape)):
        lmi.positive_definite_margin(Q)


def test_a_non_finite_matrix_is_a_named_error():
    with pytest.raises(ValueError, match="Q must be finite"):
        lmi.positive_definite_margin(np.array([[1.0, np.nan], [0.0, 1.0]]))


def test_matrices_of_different_sizes_and_an_empty_list_are_named_errors():
    with pytest.raises(ValueError, match=r"all matrices must be 2x2; got shapes \[\(2, 2\), \(3, 3\)\]"):
        lmi.certify_rate([-np.eye(2), -np.eye(3)], 0.1)
    with pytest.raises(ValueError, match=r"A\[1\] must be a non-empty square matrix; got shape \(2, 3\)"):
        lmi.certify_rate([-np.eye(2), np.ones((2, 3))], 0.1)
    with pytest.raises(ValueError, match="need at least one matrix A"):
        lmi.certify_rate([], 0.1)


# --------------------------------------------------------------------------- the spectral bound is a minimum


@pytest.mark.parametrize("slow", [0, 1, 2])
def test_spectral_bound_is_the_slowest_matrix_wherever_it_is_in_the_list(slow):
    """diag(-3, -4), diag(-5, -6) and the slowest diag(-1, -2), the slowest at position ``slow``.

    -max Re lambda of each: 3, 5 and 1, so the bound on any common rate is min = 1, attained by the
    slow matrix along e_1 (eigenvalue -1). At alpha = 2 (allowed by the other two) it fails on it.
    """
    others = [np.diag([-3.0, -4.0]), np.diag([-5.0, -6.0])]
    As = others[:slow] + [np.diag([-1.0, -2.0])] + others[slow:]
    per = [3.0, 5.0]
    per.insert(slow, 1.0)
    r = lmi.certify_rate(As, 2.0)
    assert r.verdict == FAILS
    assert r.details["spectral_bound"] == 1.0
    assert r.details["spectral_bound_per_matrix"] == per
    cx = r.eig_check["counterexample"]
    assert cx["matrix_index"] == slow and cx["eigenvalue"] == -1.0
    np.testing.assert_allclose(np.abs(cx["eigenvector"]), [1.0, 0.0], atol=1e-15)
    # and just inside the bound (alpha = 0.999 < 1) P = I certifies the rate for all three
    assert lmi.certify_rate(As, 0.999).verdict == HOLDS


# --------------------------------------------------------------------------- the infeasibility certificate


def _fake_infeasible(monkeypatch, *, dual_status="optimal", Z=None):
    """lmi.solve: the rate problem (variable P) 'infeasible'; the dual problem (Z0) ``dual_status`` with Z0 = Z."""

    def fake(problem, *, solvers=lmi.DEFAULT_SOLVERS, **kw):
        names = {v.name(): v for v in problem.variables()}
        if "P" in names:
            names["P"]._value = None
            status = "infeasible"
        else:
            names["Z0"]._value = None if Z is None else np.asarray(Z, dtype=float)
            status = dual_status
        return lmi.SolveOutcome(status, "FAKE", "0", cp.__version__, None,
                                ({"solver": "FAKE", "version": "0", "status": status},), ("FAKE",))

    monkeypatch.setattr(lmi, "solve", fake)


@pytest.mark.parametrize("dual_status, Z", [("solver_error", None), ("infeasible", None), ("optimal", None)])
def test_no_dual_certificate_rules_out_nothing(monkeypatch, dual_status, Z):
    """The rate problem 'infeasible', but the dual solve gives no Z: nothing is proved.

    The record then says the certificate rules out cond(P) <= 0, i.e. no P at all (every P has
    cond(P) >= 1), and the verdict is inconclusive (A = -I at alpha = 0.5 < 1 is in fact feasible).
    """
    _fake_infeasible(monkeypatch, dual_status=dual_status, Z=Z)
    r = lmi.certify_rate(-np.eye(2), 0.5)
    assert r.verdict == INCONCLUSIVE
    cert = r.details["infeasibility_certificate"]
    assert cert["passed"] is False and cert["kappa_ruled_out"] == 0.0 and cert["status"] == dual_status
    assert "rules out only cond(P) <= 0)" in r.reason


def test_dual_certificate_traces_from_a_given_Z(monkeypatch):
    """A = [[-1, 10], [0, -1]], alpha = 0.5, Z0 = e_2 e_2^T.

    With B = A + alpha I, W = B Z + Z B^T = [[0, 10], [10, -1]] (B e_2 = (10, -0.5)), eigenvalues
    (-1 +- sqrt(401)) / 2: tr W+ = (sqrt(401) - 1) / 2, tr W- = (sqrt(401) + 1) / 2 and the
    condition numbers ruled out are those below their ratio, about 0.905 < 1: no P at all, so inconclusive.
    """
    s = np.sqrt(401.0)
    _fake_infeasible(monkeypatch, Z=[[0.0, 0.0], [0.0, 1.0]])
    r = lmi.certify_rate(np.array([[-1.0, 10.0], [0.0, -1.0]]), 0.5)
    cert = r.details["infeasibility_certificate"]
    assert cert["trace_W_plus"] == pytest.approx((s - 1) / 2, rel=1e-14)
    assert cert["trace_W_minus"] == pytest.approx((s + 1) / 2, rel=1e-14)
    assert cert["kappa_ruled_out"] == pytest.approx((s - 1) / (s + 1), rel=1e-14)
    np.testing.assert_allclose(np.sort(cert["W_eigenvalues"]), [(-1 - s) / 2, (-1 + s) / 2], rtol=1e-14)
    assert r.verdict == INCONCLUSIVE and not cert["passed"]
    # the eigenvalue check lists the numbers, not the Z matrices (those are in r.matrices)
    assert "Z" not in r.eig_check["infeasibility_check"] and "W_eigenvalues" in r.eig_check["infeasibility_check"]
    np.testing.assert_array_equal(r.matrices["Z0"], [[0.0, 0.0], [0.0, 1.0]])


@pytest.mark.parametrize("side, fails", [(1 + 1e-6, True), (1 - 1e-6, False)])
def test_dual_certificate_threshold_just_inside_and_outside(monkeypatch, side, fails):
    """The certificate proves 'fails' when it rules out every P with cond(P) <= KAPPA_MEANINGFUL = 1e8.

    A = [[-1, c], [0, -1]], alpha = 0.5 (B = A + alpha I), Z0 = [[c^2, c], [c, 1]] (rank one, PSD):
    W = B Z + Z B^T = [[-c^2 + 2 c^2, -c + c], [., -1]] = diag(c^2, -1), so tr W+ / tr W- = c^2.
    With c^2 = 1e8 (1 +- 1e-6) the ratio is just above / just below the threshold.
    """
    c = np.sqrt(lmi.KAPPA_MEANINGFUL * side)
    _fake_infeasible(monkeypatch, Z=[[c * c, c], [c, 1.0]])
    r = lmi.certify_rate(np.array([[-1.0, c], [0.0, -1.0]]), 0.5)
    cert = r.details["infeasibility_certificate"]
    assert cert["kappa_ruled_out"] == pytest.approx(c * c, rel=1e-10)
    assert cert["passed"] is fails
    assert r.verdict == (FAILS if fails else INCONCLUSIVE)


# --------------------------------------------------------------------------- more cross-checks made to disagree


def test_three_dimensional_array_of_matrices_is_a_list():
    """A (m, n, n) array is m matrices, as a list of them: diag(-1, -3) and diag(-2, -0.5) share P at rate 0.4."""
    As = np.stack([np.diag([-1.0, -3.0]), np.diag([-2.0, -0.5])])
    r = lmi.certify_rate(As, 0.4)
    assert r.verdict == HOLDS and len(r.eig_check["lyapunov_eig_max"]) == 2
    assert r.details["spectral_bound_per_matrix"] == [1.0, 0.5]


def test_counterexample_direction_is_printed_to_four_digits():
    """sym(Q) = [[0, 1], [1, 0]]: lambda_min = -1 along (1, -1)/sqrt(2) = +-(0.70710678, -0.70710678)."""
    r = lmi.positive_definite_margin(np.array([[0.0, 1.0], [1.0, 0.0]]))
    assert r.verdict == FAILS
    assert re.search(r"along v = \[ ?-?0\.7071 +-?0\.7071\] the form E\^T Q E = -1 \|E\|\^2", r.reason)


def test_rate_certificate_of_a_three_by_three_P_reports_its_extreme_eigenvalues(monkeypatch):
    """A = -I (3x3), alpha = 0.5, P = diag(1, 3, 2): A^T P + P A + P = -P <= 0; eig(P) = 1, 2, 3, cond 3."""
    _fake_solver(monkeypatch, P=np.diag([1.0, 3.0, 2.0]))
    r = lmi.certify_rate(-np.eye(3), 0.5)
    assert r.verdict == HOLDS
    assert (r.eig_check["P_eig_min"], r.eig_check["P_eig_max"], r.eig_check["P_cond"]) == (1.0, 3.0, 3.0)
    assert r.eig_check["lyapunov_eig_max"] == [-1.0]


@pytest.mark.parametrize("scale", [1.0, 0.5])
def test_a_negative_definite_P_certifies_nothing(monkeypatch, scale):
    """A = I (unstable), P = -scale I: A^T P + P A + 2 alpha P = -(2 + 2 alpha) scale I <= 0, but V = x^T P x < 0
    is no Lyapunov function. The numpy check must refuse it (lambda_min(P) <= 0, cond(P) undefined: inf)."""
    _fake_solver(monkeypatch, P=-scale * np.eye(2))
    r = lmi.certify_rate(np.eye(2), 0.5)
    assert r.eig_check["passed"] is False
    assert r.eig_check["P_eig_min"] == -scale and r.eig_check["P_cond"] == float("inf")
    assert r.verdict == FAILS  # and A's eigenvalue +1 > -alpha shows that no P exists


def test_rate_certificate_round_off_bound_at_exact_equality(monkeypatch):
    """margin = 2^-20, alpha = 1 + margin, A = -I, P = I: lambda_max = 2 (alpha - 1) = 2^-19 = 2 margin
    lambda_min(P) exactly in binary; the check accepts lambda_max <= the bound, so equality holds."""
    margin = 2.0**-20
    _fake_solver(monkeypatch, P=np.eye(2))
    r = lmi.certify_rate(-np.eye(2), 1.0 + margin, margin=margin)
    assert r.eig_check["lyapunov_eig_max"][0] == r.eig_check["bound"] == 2.0**-19
    assert r.verdict == HOLDS


@pytest.mark.parametrize("tol, steps", [(2.0**-10, 11), (2.0**-10 * (1 + 1e-9), 10)])
def test_bisection_stops_when_the_bracket_is_narrower_than_tol(tol, steps):
    """Jordan block [[-1, 1], [0, -1]]: the bound 1 itself fails, then [0, 1] is halved: after k halvings the
    bracket is 2^-k (exact in binary). The rule 'stop when hi - lo < tol' takes k = 11 for tol = 2^-10
    (2^-10 is not < 2^-10) and k = 10 for a tol just above 2^-10."""
    r = lmi.best_decay_rate(np.array([[-1.0, 1.0], [0.0, -1.0]]), tol=tol)
    assert len(r.details["bisection"]) == 1 + steps
    assert r.details["gap"] == 2.0**-steps


def test_options_are_keyword_only():
    """margin, tolerances and solvers are keyword-only: a positional number is an error, not a silent margin."""
    with pytest.raises(TypeError):
        lmi.positive_definite_margin(np.eye(2), 0.5)
    with pytest.raises(TypeError):
        lmi.certify_rate(-np.eye(2), 0.5, 1e-3)
    with pytest.raises(TypeError):
        lmi.best_decay_rate(-np.eye(2), 1.0)

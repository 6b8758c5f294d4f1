"""The SOS decrease certificates (audit/sos.py) and the decrease condition of (67) on a region (audit/decrease.py).

Known answers, each derived here by hand:

* ``x' = -x - x^3 + y``, ``y' = -x - y - y^3``: with ``V = x^2 + y^2``,
  ``V' = 2x(-x - x^3 + y) + 2y(-x - y - y^3) = -2V - 2x^4 - 2y^4``, so ``V' <= -gamma V`` for every
  ``gamma <= 2``; the linear part ``[[-1, 1], [-1, -1]]`` has eigenvalues ``-1 +- i``, so along its solutions
  every quadratic ``V`` decays at most like ``e^(-2t)`` near the origin: no rate above 2 is true.
* ``x' = -x + w`` with ``V = x^2``, ``gamma = 1``: ``-(V' + V) + mu w^2 = x^2 - 2 x w + mu w^2``, Gram matrix
  ``[[1, -1], [-1, mu]]`` on ``(x, w)``, positive definite iff ``mu > 1``.
"""

from __future__ import annotations

import math

import mpmath
import numpy as np
import pytest
import sympy as sp

from kkv_analysis.audit import decrease, sos
from kkv_analysis.audit.items import REGION
from kkv_analysis.errors import ParameterError
from kkv_analysis.scenario import Scenario

x, y, w = sp.symbols("x y w", real=True)
CUBIC = [-x - x ** 3 + y, -x - y - y ** 3]


def test_the_decrease_polynomial_is_the_one_derived_by_hand():
    field = [sp.Poly(f, x, y) for f in CUBIC]
    for gamma in (sp.Rational(1), sp.Rational(19, 10)):
        got = sos.decrease_polynomial(field, (x, y), (), [[1, 0], [0, 1]], gamma, 0)
        # -(V' + gamma V) = (2 - gamma)(x^2 + y^2) + 2 x^4 + 2 y^4 (module docstring)
        assert got == sp.Poly((2 - gamma) * (x ** 2 + y ** 2) + 2 * x ** 4 + 2 * y ** 4, x, y)


@pytest.mark.parametrize("gamma, provable", [(1.99, True), (2.01, False), (2.5, False)])
def test_a_polynomial_system_certified_just_below_its_rate_and_never_above(gamma, provable):
    ans = sos.find_decrease([CUBIC], (x, y), gamma=gamma)
    if not provable:
        # no quadratic V gives a rate above 2: the SDP must not find one, and if a solver claimed one the exact
        # check would have to reject it -- never "proven"
        assert not ans.solved or not sos.verify_decrease([CUBIC], (x, y), (), ans.P, gamma, 0, ans.grams,
                                                          ans.basis).proven
        return
    assert ans.solved
    chk = sos.verify_decrease([CUBIC], (x, y), (), ans.P, gamma, 0, ans.grams, ans.basis)
    assert chk.proven and chk.failed_step is None
    assert len(ans.basis) == 5  # x, y, x^2, x y, y^2 for the quartic V'


def test_the_input_gain_is_the_derived_one():
    # x' = -x + w, V = p x^2 with P >= 1, gamma = 1: [[p, -p], [-p, mu]] >= 0 iff mu >= p >= 1, so min mu = 1
    ans = sos.find_decrease([[-x + w]], (x,), (w,), gamma=1.0, extra=lambda P: [P >> 1])
    assert ans.solved and ans.mu == pytest.approx(1.0, rel=1e-5)


@pytest.mark.parametrize("mu, proven", [(1 + 1e-12, True), (1 - 1e-12, False)])
def test_a_gram_matrix_psd_only_to_1e_12_is_caught_exactly(mu, proven):
    # Gram [[1, -1], [-1, mu]] on (x, w): least eigenvalue about (mu - 1) / 2, 5e-13 from zero either way; a
    # floating-point check cannot tell the two apart, the exact LDL^T can (pivot mu - 1)
    G = np.array([[1.0, -1.0], [-1.0, mu]])
    assert abs(np.linalg.eigvalsh(G).min()) < 1e-12
    basis = sos.gram_basis(2, 2)
    assert basis == [(1, 0), (0, 1)]
    chk = sos.verify_decrease([[-x + w]], (x,), (w,), np.array([[1.0]]), 1, mu, [G], basis)
    assert chk.proven is proven
    assert chk.failed_step == (None if proven else "Q_0 > 0")


def test_a_gram_matrix_for_another_polynomial_fails_the_identity_or_the_basis():
    # the Gram matrix of x^2 - 2 x w + 2 w^2 against the claim with mu = 2 and gamma = 3 (p = -x^2 - 2xw + 2w^2):
    # the projection restores the identity exactly, and then p is indefinite: the Gram check fails
    G = np.array([[1.0, -1.0], [-1.0, 2.0]])
    chk = sos.verify_decrease([[-x + w]], (x,), (w,), np.array([[1.0]]), 3, 2, [G], sos.gram_basis(2, 2))
    assert not chk.proven and chk.failed_step == "Q_0 > 0"
    # a field of degree 3 against a linear basis: the monomials x^4 cannot be produced
    chk = sos.verify_decrease([CUBIC], (x, y), (), np.eye(2), 1, 0, [np.eye(2)], [(1, 0), (0, 1)])
    assert not chk.proven and chk.failed_step == "basis"
    # P not positive definite
    chk = sos.verify_decrease([CUBIC], (x, y), (), -np.eye(2), 1, 0, [np.eye(5)], sos.gram_basis(2, 4))
    assert not chk.proven and chk.failed_step == "P > 0"


def test_bad_input_is_named():
    with pytest.raises(ParameterError, match=r"fields\[0\]\[0\].*exact rational"):
        sos.find_decrease([[-0.5 * x, -y]], (x, y), gamma=1.0)
    with pytest.raises(ParameterError, match="gamma must be a finite rate"):
        sos.find_decrease([CUBIC], (x, y), gamma=math.inf)
    with pytest.raises(ParameterError, match=r"fields\[0\] must have one component per state \(2\); got 1"):
        sos.find_decrease([[-x]], (x, y), gamma=1.0)
    with pytest.raises(ParameterError, match="one Gram matrix per field"):
        sos.verify_decrease([CUBIC], (x, y), (), np.eye(2), 1, 0, [], sos.gram_basis(2, 4))
    with pytest.raises(ParameterError, match="s_max must lie in"):
        decrease.certify_region((5.0, 1.0, 20.0, 30.0), 0.0349, 1.0)
    with pytest.raises(ParameterError, match="the gain k_omega must be a positive finite number; got nan"):
        decrease.certify_region((5.0, 1.0, math.nan, 30.0), 0.0349, 0.5)
    with pytest.raises(ParameterError, match="half-band b must be a positive"):
        decrease.xi_y_enclosure(-1.0, 0.5)


def test_the_band_jacobian_enclosure():
    # Xi_y = 1 / (b (1 - tanh^2 e1)) = cosh^2(e1) / b (from (21)); checked with mpmath at 50 digits
    b, r1 = math.radians(2.0), 1.3
    lo, hi = decrease.xi_y_enclosure(b, r1)
    mpmath.mp.dps = 50
    true_hi = mpmath.cosh(mpmath.mpf(r1)) ** 2 / mpmath.mpf(b)
    assert lo == sp.Rational(1) / sp.Rational(b)
    assert mpmath.mpf(hi.p) / hi.q >= true_hi and float(hi) == pytest.approx(float(true_hi), rel=1e-14)
    assert mpmath.mpf(1) / (mpmath.mpf(b) * (1 - mpmath.tanh(r1) ** 2)) == pytest.approx(true_hi, rel=1e-40)


@pytest.fixture(scope="module")
def region():
    c = Scenario().controller
    return decrease.certify_region((c.k_xi, c.k_xi0, c.k_omega, c.k_3), math.radians(2.0), 0.5)


def test_a_kkv_region_certificate_holds_on_samples_of_the_nonlinear_model(region):
    """The certificate against the one-axis model written here from (26), (45), (49), (63), with the true
    ``Xi_y = cosh^2(e1) / b`` at each state: ``V' <= -gamma V + mu w^2`` at random states of the ellipsoid."""
    assert region.proven and 0 < region.gamma <= region.rate_ceiling
    b, c = math.radians(2.0), Scenario().controller
    P = np.array(region.P)
    L = np.linalg.cholesky(np.linalg.inv(P))
    rng = np.random.default_rng(7)
    worst = -np.inf
    for _ in range(2000):
        u = rng.normal(size=4)
        xs = L @ (u / np.linalg.norm(u)) * rng.uniform() ** 0.25  # inside x^T P x <= 1
        e0, e1, e2, e3 = xs
        assert abs(e1) < region.r1
        xi = math.cosh(e1) ** 2 / b
        w1, w2 = rng.uniform(-1, 1, 2) * 10
        f = np.array([e1, xi * e2 - c.k_xi * e1 - c.k_xi0 * e0 + w1, -(c.k_omega + 0.75) * e2 - xi * e1 + e3 + w2,
                      -c.k_3 * e3 - e2])
        vdot = 2 * xs @ P @ f
        worst = max(worst, vdot + region.gamma * xs @ P @ xs - region.mu * (w1 ** 2 + w2 ** 2))
    assert worst <= 1e-9
    # the ellipsoid lies in the slab: max |e1| over it is sqrt((P^-1)_11) < r1 = artanh(0.5)
    assert math.sqrt(np.linalg.inv(P)[1, 1]) < math.atanh(0.5)
    # the budget: mu E^2 < gamma
    assert region.mu * region.budget ** 2 < region.gamma
    assert region.ball_radius ** 2 * np.linalg.eigvalsh(P).max() <= 1


def test_a_false_rate_on_the_kkv_region_is_never_proven(region):
    # above the ceiling (the slowest mode at the slab's largest Xi_y) no quadratic V exists
    c = Scenario().controller
    cert = decrease.certify_region((c.k_xi, c.k_xi0, c.k_omega, c.k_3), math.radians(2.0), 0.5, fractions=(1.05,))
    assert not cert.proven and cert.gamma is None and cert.attempts[0]["proven"] is False


def test_the_decrease_item_and_the_repaired_chain():
    from kkv_analysis.studies.proof_audit import study as pa
    from kkv_analysis.audit.items import FAILS, AuditItem

    c = Scenario().controller
    it = decrease.decrease_item(c.k_xi, c.k_xi0, c.k_omega, c.k_3, math.radians(2.0), s_values=(0.5, 0.87))
    assert it.verdict == REGION and it.grade == "proven"
    ev = it.evidence
    assert ev["largest_region_s"] == 0.87 and ev["largest_budget"] > 0
    gammas = [r["gamma"] for r in ev["regions"]]
    assert gammas[0] > gammas[1] > 0  # the rate falls toward the band edge
    thm = AuditItem("theorem1", "c", "m", FAILS, grade="sampled")
    link = AuditItem("eq30", "c", "m", FAILS, grade="sampled")
    out = pa.with_proof_chain([link, thm, it])
    chain = next(i for i in out if i.id == "theorem1").evidence["proof_chain"]
    assert chain["breaks_first_at"] == "(30)" and chain["largest_approximation_error_budget"] is None
    rep = chain["certified_chain"]
    assert rep["budget"] == ev["largest_budget"] and rep["grade"] == "proven"
    assert f"stays within {ev['largest_budget_region_s']:g} b of its command" in rep["statement"]


def test_lemma4_vector_form_on_the_whole_exact_region():
    from kkv_analysis.audit import regions

    recs = regions.lemma4_records(0.2554)
    vec = next(r for r in recs if "whole exact region" in r["what"])
    assert vec["grade"] == "proven" and all(i["status"] == "identical" for i in vec["identities"])
    # the inequality the argument proves, sum_i tanh^2(x_i) >= tanh^2(||x||), on samples (equality on the axes)
    rng = np.random.default_rng(3)
    X = rng.normal(size=(5000, 3)) * rng.uniform(0, 3, size=(5000, 1))
    assert np.all(np.sum(np.tanh(X) ** 2, axis=1) >= np.tanh(np.linalg.norm(X, axis=1)) ** 2 - 1e-15)
    assert np.tanh(2.0) ** 2 == pytest.approx(np.sum(np.tanh([2.0, 0.0, 0.0]) ** 2), rel=0, abs=0)
    # just outside the exact boundary atanh(1/4) on an axis the vector form fails: the region is tight
    s0 = math.atanh(0.25)
    assert 1 - 16 * np.tanh(s0 * (1 - 1e-9)) ** 2 > 0 > 1 - 16 * np.tanh(s0 * (1 + 1e-9)) ** 2


def test_the_readme_sos_example_runs_and_says_what_its_comments_say(capsys):
    from readme_blocks import run_python_block

    code = run_python_block("`find_decrease` and `verify_decrease`")
    assert "find_decrease" in code
    assert capsys.readouterr().out.splitlines() == ["1.99 proven", "2.01 not proven"]


def test_the_exact_fields_are_the_float_matrix_of_the_ceiling():
    gains = (5.0, 1.0, 20.0, 30.0)
    xi = sp.Rational(123, 4)
    field = decrease.axis_fields(*gains, (xi,))[0]
    A = np.array([[float(sp.diff(f, v)) for v in decrease.AXIS_STATES] for f in field])
    assert np.array_equal(A, decrease.axis_matrix(gains, float(xi)))
    w1, w2 = decrease.AXIS_INPUTS
    assert [sp.diff(f, w1) for f in field] == [0, 1, 0, 0] and [sp.diff(f, w2) for f in field] == [0, 0, 1, 0]


def test_a_solve_out_of_time_ends_without_a_certificate():
    ans = sos.find_decrease([CUBIC], (x, y), gamma=1.9, max_seconds=1e-4)
    assert not ans.solved and ans.P is None and ans.status != "optimal"
    with pytest.raises(ParameterError, match=r"max_seconds must be a positive finite time \[s\]; got 0"):
        sos.find_decrease([CUBIC], (x, y), gamma=1.9, max_seconds=0)


def test_a_field_without_an_equilibrium_at_the_origin_fails_the_basis_step():
    # x' = -x + 1, V = x^2: -(V' + V) = x^2 - 2x has a linear term no product of the basis (x) produces
    chk = sos.verify_decrease([[-x + 1]], (x,), (), np.array([[1.0]]), 1, 0, [np.array([[1.0]])], [(1,)])
    assert not chk.proven and chk.failed_step == "basis" and chk.details["missing_monomials"] == [[1]]

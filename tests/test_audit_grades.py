"""The evidence grades of the proof audit: the findings it makes, each with its grade, and the arguments behind them.

:func:`assert_audit_grades` checks a saved quick audit (the JSON and page 1 of its report); it is called by
``tests/test_repository_studies.py`` on the quick run it already makes (so the audit is not run twice). The
tests here check the checker itself on tampered copies, and re-check the exact witnesses of the audit's
matrix findings independently (Python fractions, sympy's own LDL^T), from the paper's Q of (30).
"""

from __future__ import annotations

import copy
from fractions import Fraction

import pytest
import sympy as sp

from kkv_analysis.evidence import GRADES

#: The audit's findings with the verdict and the grade each must carry (paper's Sec. 4 gains and functions).
EXPECTED = {
    # refuted, each by a point or an exact witness
    "eq5": ("fails", "counterexample"), "sec4-actuator": ("fails", "counterexample"),
    "eq12": ("fails", "counterexample"), "eq43": ("fails", "counterexample"), "eq30": ("fails", "counterexample"),
    "eq68": ("fails", "counterexample"), "theorem1": ("fails", "counterexample"),
    # true on a stated region (proven there) and refuted outside it
    "assumption3": ("holds only on a region", "proven"), "lemma2": ("holds only on a region", "proven"),
    "lemma4": ("holds only on a region", "proven"), "eq24": ("holds only on a region", "proven"),
    "eq24-26": ("holds only on a region", "proven"), "eq49-56": ("holds only on a region", "proven"),
    "eq68-recomputed": ("holds only on a region", "proven"), "eq67-sos": ("holds only on a region", "proven"),
    # what numbers cannot decide
    "lemma5": ("not numerically checkable", "not_checkable"), "eq67-trajectories": ("inconclusive", "simulated"),
    # what holds, and how
    "lemma1": ("holds", "proven"), "lemma3": ("holds", "proven"), "assumption1": ("holds", "proven"),
    "assumption2": ("holds", "proven"), "eq1-4": ("holds", "proven"), "eq6-8": ("holds", "sampled"),
    "eq28-30": ("holds", "proven"), "eq31-33": ("holds", "proven"), "eq34": ("holds", "proven"),
    "eq38-42": ("holds", "proven"), "eq44-45": ("holds", "proven"), "eq50-51": ("holds", "proven"),
    "eq53-55": ("holds", "proven"), "eq60-65": ("holds", "proven"), "eq66-67": ("holds", "proven"),
    "eq30-decay": ("holds", "proven"),
}


def assert_audit_grades(result: dict, page1: str) -> None:
    """Every item graded as :data:`EXPECTED`; page 1 counts them; proven/counterexample rest on recorded arguments."""
    items = {it["id"]: it for it in result["items"]}
    assert set(items) == set(EXPECTED), sorted(set(items) ^ set(EXPECTED))
    for i, (verdict, grade) in EXPECTED.items():
        it = items[i]
        assert (it["verdict"], it["grade"]) == (verdict, grade), (i, it["verdict"], it["grade"], it["summary"])
        assert it["grade"] in GRADES
        if grade in ("proven", "counterexample"):
            records = it["evidence"].get("rigorous")
            assert records, i
            for r in records:
                assert r["what"] and r["region"] and r["method"], (i, r)
                assert r.get("agrees", True) is not False, (i, r["what"])
            supporting = [r for r in records if r["role"] == "supports"]
            assert supporting and all(r["grade"] in ("proven", "counterexample") for r in supporting), i
            if grade == "counterexample":
                assert any(r["grade"] == "counterexample" for r in supporting), i
            if verdict == "holds":
                assert all(r["grade"] == "proven" for r in supporting), i
    # the proof as a chain: it breaks first at (30) (gamma = 0), then at (43) and (68), for every budget E
    chain = items["theorem1"]["evidence"]["proof_chain"]
    assert chain["breaks_first_at"] == "(30)" and chain["broken_links"] == ["(30)", "(43)", "(68)"]
    assert chain["largest_approximation_error_budget"] is None
    # repaired with the SOS certificate of eq67-sos, the chain closes for one axis with a positive budget E
    assert chain["certified_chain"]["budget"] > 0 and chain["certified_chain"]["grade"] == "proven"
    counts = result["grade_counts"]
    assert counts == {g: sum(e[1] == g for e in EXPECTED.values()) for g in GRADES}
    flat = " ".join(page1.split())
    assert "By how each verdict was established:" in flat
    assert f"{counts['proven']} proven by exact or interval arithmetic over the stated region" in flat
    assert f"{counts['counterexample']} decided by a counterexample" in flat


def _fake() -> tuple[dict, str]:
    rec = {"what": "w", "region": "r", "method": "m", "grade": "proven", "role": "supports"}
    ce = dict(rec, grade="counterexample")
    items = []
    for i, (v, g) in EXPECTED.items():
        ev = {"rigorous": [dict(rec)] + ([dict(ce)] if g == "counterexample" else [])} \
            if g in ("proven", "counterexample") else {}
        if i == "theorem1":
            ev["proof_chain"] = {"breaks_first_at": "(30)", "broken_links": ["(30)", "(43)", "(68)"],
                                 "largest_approximation_error_budget": None,
                                 "certified_chain": {"budget": 0.4, "grade": "proven"}}
        items.append({"id": i, "verdict": v, "grade": g, "summary": "", "evidence": ev})
    counts = {g: sum(e[1] == g for e in EXPECTED.values()) for g in GRADES}
    page = (f"By how each verdict was established: {counts['proven']} proven by exact or interval arithmetic over "
            f"the stated region; {counts['counterexample']} decided by a counterexample re-evaluated exactly.")
    return {"items": items, "grade_counts": counts}, page


def test_the_grade_checker_passes_a_good_result_and_catches_each_defect():
    good, page = _fake()
    assert_audit_grades(good, page)
    defects = []
    bad = copy.deepcopy(good)
    bad["items"][0]["grade"] = "sampled"  # a counterexample finding downgraded
    defects.append(bad)
    bad = copy.deepcopy(good)
    next(it for it in bad["items"] if it["id"] == "lemma1")["evidence"] = {}  # proven without its argument
    defects.append(bad)
    bad = copy.deepcopy(good)
    next(it for it in bad["items"] if it["id"] == "eq34")["evidence"]["rigorous"][0]["agrees"] = False
    defects.append(bad)
    bad = copy.deepcopy(good)
    next(it for it in bad["items"] if it["id"] == "eq12")["evidence"]["rigorous"].pop()  # no counterexample left
    defects.append(bad)
    for d in defects:
        with pytest.raises(AssertionError):
            assert_audit_grades(d, page)
    with pytest.raises(AssertionError):
        assert_audit_grades(good, "page one without the grade counts")


def test_the_exact_witness_of_30_refutes_positive_definiteness_independently():
    # Q of (30) typed from the paper at Sec. 4's gains k_xi = 5, k_xi0 = 1: sym(Q) = [[0, 0], [0, 5 I]] in 3 x 3 blocks
    from kkv_analysis.audit.certificates import sym_q_records

    recs, info = sym_q_records(5.0, 1.0)
    assert recs[0]["grade"] == "counterexample" and not info["positive_definite"]
    v = [Fraction(x) for x in recs[0]["pd"]["witness"]]
    k, k0 = Fraction(5), Fraction(1)
    Q = [[Fraction(0)] * 6 for _ in range(6)]
    for i in range(3):
        Q[i][3 + i], Q[3 + i][i], Q[3 + i][3 + i] = Fraction(-1), k0, k
    vQv = sum(v[i] * Q[i][j] * v[j] for i in range(6) for j in range(6))  # E^T Q E sees only sym(Q)
    assert vQv <= 0 and any(v)
    # just off the paper's gain the witness is strictly negative: k_xi0 = 1 + 2^-20 makes sym(Q) indefinite
    recs2, _ = sym_q_records(5.0, 1.0 + 2.0**-20)
    v2 = [Fraction(x) for x in recs2[0]["pd"]["witness"]]
    k0 = Fraction(1.0 + 2.0**-20)
    for i in range(3):
        Q[3 + i][i] = k0
    assert sum(v2[i] * Q[i][j] * v2[j] for i in range(6) for j in range(6)) < 0


def test_the_e01_rate_certificate_rechecked_with_sympy():
    # the certificate P of the e0, e1 dynamics at alpha just below the true rate (5 - sqrt 21)/2 = 0.2087: P > 0 and
    # -(A^T P + P A + 2 alpha P) > 0, decided by sympy's own LDL^T on the exact rationals
    import numpy as np

    from kkv_analysis.audit import lmi
    from kkv_analysis.audit.certificates import rate_records
    from kkv_analysis.audit.theorem import e01_dynamics

    A = e01_dynamics(5.0, 1.0)
    dec = lmi.best_decay_rate(A)
    recs, info = rate_records([A], dec.matrices["P"], dec.value, what="t", region="r")
    assert recs[0]["grade"] == "proven"
    alpha = info["alpha_exact"]
    assert alpha <= (5 - 21 ** 0.5) / 2  # no quadratic certificate beats the slowest eigenvalue
    Pn = np.asarray(dec.matrices["P"])
    P = sp.Matrix(6, 6, lambda i, j: (sp.Rational(Pn[i, j]) + sp.Rational(Pn[j, i])) / 2)
    Aq = sp.Matrix(6, 6, lambda i, j: sp.Rational(A[i, j]))
    M = -(Aq.T * P + P * Aq + 2 * sp.Rational(alpha) * P)
    for X in (P, M):
        _, D = X.LDLdecomposition(hermitian=False)
        assert all(D[i, i] > 0 for i in range(6))
    # at a rate above the true one no P can exist: the exact check must refuse it
    recs_hi, info_hi = rate_records([A], dec.matrices["P"], 0.3, what="t", region="r")
    assert info_hi["alpha_exact"] is None or info_hi["alpha_exact"] < (5 - 21 ** 0.5) / 2

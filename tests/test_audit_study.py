"""The proof audit: the matrix Q of (30), the rate gamma of (68), Theorem 1, V along trajectories, the study."""

from __future__ import annotations


import numpy as np
import pytest

from kkv_analysis.audit import theorem, trajectory
from kkv_analysis.audit.items import FAILS, HOLDS, INCONCLUSIVE, REGION
from kkv_analysis.blocks.controller import ControllerParams, controller_law
from kkv_analysis.closed_loop import build_closed_loop, initial_state
from kkv_analysis.scenario import Scenario
from kkv_analysis.studies.proof_audit.study import draw_plot


@pytest.fixture(scope="module")
def items():
    return {it.id: it for it in theorem.theorem_items(Scenario(), grid=2)}


def test_q_of_30_is_not_positive_definite(items):
    # sym(Q) = [[0, (k0 - 1)/2 I], [(k0 - 1)/2 I, k I]]: with k0 = 1 its eigenvalues are 0 and k = 5
    it = items["eq30"]
    assert it.verdict == FAILS
    assert it.evidence["lambda_min_sym_Q"] == pytest.approx(0.0, abs=1e-12)
    # the eigenvalues of the non-symmetric Q: s^2 - k s + k0 = 0 -> (5 -+ sqrt 21)/2
    assert min(it.evidence["eigenvalues_of_Q_itself"]) == pytest.approx((5 - np.sqrt(21)) / 2, rel=1e-9)


def test_q_fails_for_any_k_xi0():
    # for k0 != 1 the symmetric part is indefinite: lambda_min = (k - sqrt(k^2 + (k0 - 1)^2)) / 2 < 0
    s = Scenario(controller=ControllerParams(k_xi=5.0, k_xi0=3.0))
    it = {i.id: i for i in theorem.theorem_items(s, grid=2, region_seconds=0.5)}["eq30"]
    assert it.verdict == FAILS
    assert it.evidence["lambda_min_sym_Q"] == pytest.approx((5 - np.sqrt(25 + 4)) / 2, rel=1e-9)


def test_best_decay_rate_of_e0_e1_dynamics(items):
    # [[0, I], [-k0 I, -k I]] has eigenvalues (-k -+ sqrt(k^2 - 4 k0))/2; the slowest (-5 + sqrt 21)/2
    it = items["eq30-decay"]
    assert it.verdict == HOLDS
    assert it.evidence["lmi"]["value"] == pytest.approx((5 - np.sqrt(21)) / 2, abs=2e-4)  # bisection tol 1e-4
    P = np.asarray(it.evidence["lmi"]["matrices"]["P"])
    assert np.linalg.eigvalsh(P).min() > 0


def test_gamma_as_printed_is_zero_and_theorem_does_not_follow(items):
    assert items["eq68"].verdict == FAILS and items["eq68"].evidence["gamma_with_sym_Q"] == 0.0
    assert items["eq68"].evidence["terms_with_sym_Q"]["eta_G sigma_G"] == pytest.approx(0.5)  # 5 * 0.1
    rec = items["eq68-recomputed"]
    assert rec.verdict == REGION and 0 < rec.evidence["gamma_recomputed"] <= 0.5
    assert items["theorem1"].verdict == FAILS


def test_theorem_items_grades_and_the_certificate_between_grid_points(items):
    grades = {i: it.grade for i, it in items.items()}
    assert grades == {"eq30": "counterexample", "eq30-decay": "proven", "eq68": "counterexample",
                      "eq68-recomputed": "proven", "theorem1": "counterexample"}
    rec = items["eq68-recomputed"].evidence
    # the exact rate at the grid points is at most the solver's and within 1e-3 of it (the back-off steps)
    assert rec["alpha_exact_grid"] <= rec["alpha_solver"] and rec["alpha_exact_grid"] >= 0.999 * rec["alpha_solver"]
    # between the grid points the same P proves a rate over the whole region, at most the grid's
    assert rec["alpha_whole_region"] is not None and 0 < rec["alpha_whole_region"] <= rec["alpha_exact_grid"]
    region_rec = next(r for r in rec["rigorous"] if "whole region" in r["what"])
    assert region_rec["grade"] == "proven" and region_rec["role"] == "supports"
    assert "every point" in items["eq68-recomputed"].region
    assert rec["gamma_recomputed_whole_region"] == pytest.approx(2 * rec["alpha_whole_region"])


def test_v_at_start_equals_its_definition():
    # at t = 0: e0 = 0, Delta G^ = 0, Theta^ = 0, r = 0 and u(0) consistent (e3 = 0), so
    # V(0) = 1/2 |e1(0)|^2 + 1/2 |e2(0)|^2, with e1, e2 from the law at the initial state
    s = Scenario(t_final=0.2)
    loop = build_closed_loop(s)
    x0 = initial_state(loop, s)
    sl = loop.block_slices
    inp = np.concatenate([x0[0:6], np.zeros(3), loop.reference_signals(0.0, x0, s)])
    law = controller_law(x0[sl["controller"]], inp, s.controller, s.actuator)
    v0 = 0.5 * law.e1 @ law.e1 + 0.5 * law.e2 @ law.e2
    a = trajectory.lyapunov_along(s, gamma=0.0)
    assert a["V0"] == pytest.approx(v0, rel=1e-9)
    assert np.all(np.isfinite(a["V"])) and a["eps_f_needed"] >= a["required"][0]


def test_trajectory_item_is_inconclusive_with_numbers():
    it = trajectory.trajectory_item([("short", Scenario(t_final=0.5))], gamma=0.1, gamma_label="test")
    assert it.verdict == INCONCLUSIVE
    run = it.evidence["runs"]["short"]
    assert run["eps_f_needed"] > run["computable_at_t"]  # the unknown parts of eps_f would have to cover the rest
    assert it.plot is not None and len(draw_plot(it.plot).axes) == 2
    # 0.5 s ends before the first jump of the reference (at half its period, 5 s): the finding says so
    assert run["reference_jumps_in_horizon"] == 0 and "start-up transient only" in it.summary
    assert "after the first second" not in it.summary  # the run is shorter than that


def test_trajectory_item_counts_the_reference_jumps_it_meets():
    import dataclasses

    s = Scenario(t_final=0.5)
    # period 0.8 s: the commands jump at 0.4 s, inside the horizon (just inside: 0.4 < 0.5)
    s = dataclasses.replace(s, reference=dataclasses.replace(s.reference, period_s=(0.8, 0.8, 0.8)))
    it = trajectory.trajectory_item([("jumping", s)], gamma=0.1, gamma_label="test")
    assert it.evidence["runs"]["jumping"]["reference_jumps_in_horizon"] == 1
    assert "start-up transient only" not in it.summary and "start-up" not in it.headline




def _item(id_, verdict, summary, **kw):
    from kkv_analysis.audit.items import AuditItem, Row

    kw.setdefault("region", "a stated region" if verdict == REGION else "")
    kw.setdefault("grade", "not_checkable" if verdict == "not numerically checkable" else "sampled")
    return AuditItem(id_, "claim", "method", verdict, summary=summary, title="title", rows=(Row("x", "$1$"),), **kw)


def test_bottom_line_and_verdict_order_from_constructed_items():
    # no audit run: the first page is computed from the items' verdicts alone
    from kkv_analysis.studies.proof_audit import study as pa

    items = (
        _item("lemma1", "holds", "holds: constants as printed."),
        _item("eq30", "fails", "fails: Q is indefinite"),
        _item("theorem1", "fails", "fails: the conclusion does not follow"),
        _item("lemma2", "holds only on a region", "only for $|theta| < 90°$"),
    )
    result = pa.ProofAuditResult(title="t", source="s.toml", quick=True, items=items,
                                 provenance=pa.Provenance("0", "c", "3", "0" * 64, {}))
    pieces = pa.bottom_line(result)
    text = "".join(str(p) for p in pieces)
    assert text.startswith("Of the 4 statements")
    assert "2 fails, 1 holds only on a region, 1 holds" in text
    assert "Theorem 1 (bounded signals, tracking errors converging to zero) fails: the conclusion does not follow." in text
    assert "fails: fails" not in text and "Failing steps: (30) " in text
    order = sorted(items, key=lambda it: pa.SEVERITY.index(it.verdict))
    assert [it.id for it in order] == ["eq30", "theorem1", "lemma2", "lemma1"]
    assert [row[1] for row in pa._verdict_rows(result)] == ["fails", "fails", "holds only on a region", "holds"]


def test_the_proof_chain_names_the_first_link_that_breaks():
    from kkv_analysis.audit.items import AuditItem, Row
    from kkv_analysis.studies.proof_audit import study as pa

    def it(i, verdict, grade="sampled"):
        return AuditItem(i, "c", "m", verdict, grade=grade, rows=(Row("x", "$1$"),),
                         region="r" if verdict == REGION else "")

    items = [it("eq24", REGION), it("eq30", FAILS), it("eq43", FAILS), it("eq68", FAILS), it("theorem1", FAILS)]
    out = pa.with_proof_chain(items)
    chain = out[-1].evidence["proof_chain"]
    assert chain["breaks_first_at"] == "(30)" and chain["broken_links"] == ["(30)", "(43)", "(68)"]
    assert chain["restricted_by"] == ["(24)"] and chain["largest_approximation_error_budget"] is None
    assert out[-1].rows[-1].value == "(30)" and "(43), (68)" in out[-1].rows[-1].reference
    # no failing link: nothing breaks (and the budget is not claimed)
    ok = pa.with_proof_chain([it("eq24", HOLDS), it("theorem1", FAILS)])
    assert ok[-1].evidence["proof_chain"]["breaks_first_at"] is None
    assert pa.with_proof_chain([it("eq24", HOLDS)]) == [it("eq24", HOLDS)]  # no Theorem 1: unchanged

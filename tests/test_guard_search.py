"""Guards on the worst-case search's reductions and its evaluation cache (issue 34).

:class:`kkv_analysis.montecarlo.search.Evaluator` turns records into costs (the optimiser minimises them),
keeps the best (least cost) and the first failing record, and the running worst value per evaluation; it
reads evaluations from the store and submits only the missing members, each once per batch. The box, the
store and the submitter below are stand-ins with the same methods (the member of a unit point ``q`` is
``{"p": q}``; the "simulation" returns a record whose values are set per member), so the expected costs,
choices and submissions are derived by hand.

Inventory (function: the reduction; the input that separates the alternatives):

========================  ===========================================  =======================================
function                  reduction                                    made to differ
========================  ===========================================  =======================================
_band_cost                distance, less the unrun share if stopped    a stopped run of larger distance
_tracking_value           late error, else the whole-run max           late NaN
_disk_value               unstable/marginal 0; not stable None         each status
Objective.worse/badness   by sense                                     min vs max objectives
Evaluator.evaluate        best = least cost (first on ties); first     ties; a later failure; a cached member;
                          failure; cache; one submission per member    a member twice in one batch
Evaluator.convergence     running worst by the objective's sense       a better value after a worse
========================  ===========================================  =======================================
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from kkv_analysis.montecarlo import search as se


def _rec(outcome="completed", dist=1.0, late=0.1, whole=0.5, t_end=10.0, band=False, margins=None, key=""):
    return {"key": key, "outcome": outcome, "band_distance_deg": dist, "max_error_after_transient_deg": late,
            "max_error_deg": whole, "t_end_s": t_end, "band_violation": band, "margins": margins}


def test_the_band_cost_charges_a_stopped_run_its_unrun_share():
    # completed, distance 0.4: cost 0.4. Stopped at 2.5 s of 10 s with distance 0.6: 0.6 - (1 - 0.25) = -0.15,
    # below the completed run's although its distance is larger: a run that stops is worse
    assert se._band_cost(_rec(dist=0.4), 10.0) == pytest.approx(0.4)
    assert se._band_cost(_rec("band_left", dist=0.6, t_end=2.5), 10.0) == pytest.approx(-0.15)
    assert se._band_cost(_rec("error"), 10.0) == se.NOT_A_MEMBER
    assert se._band_cost(_rec(dist=math.inf), 10.0) == se.NOT_A_MEMBER


def test_the_tracking_value_falls_back_to_the_whole_run_and_the_disk_value_reads_the_status():
    assert se._tracking_value(_rec(late=0.3, whole=2.0)) == 0.3
    assert se._tracking_value(_rec(late=math.nan, whole=2.0)) == 2.0  # a horizon shorter than the transient
    assert se._tracking_value(_rec(late=None, whole=None)) is None
    assert se._tracking_cost(_rec(late=0.3), 10.0) == -0.3  # larger error: lower cost (the worst is sought)
    assert se._disk_value(_rec(margins={"status": "unstable"})) == 0.0
    assert se._disk_value(_rec(margins={"status": "marginal"})) == 0.0
    assert se._disk_value(_rec(margins={"status": "trim_failed", "disk_alpha_input_output": None})) is None
    assert se._disk_value(_rec(margins={"status": "stable", "disk_alpha_input_output": "inf"})) == math.inf
    assert se._disk_cost(_rec(margins={"status": "stable", "disk_alpha_input_output": "inf"}), 1.0) == se.NOT_A_MEMBER
    band, track = se.OBJECTIVES["band_distance"], se.OBJECTIVES["tracking_error"]
    assert band.worse(0.1, 0.2) and not band.worse(0.2, 0.1) and not band.worse(0.2, 0.2)
    assert track.worse(0.2, 0.1) and not track.worse(0.1, 0.2)


class _Store:
    def __init__(self, found):
        self.found, self.written = dict(found), []

    def get(self, keys, kind):
        return {k: self.found[k] for k in keys if k in self.found}

    def write(self, items):
        self.written += [k for k, _, _ in items]


def _evaluator(records, stored=(), objective="band_distance"):
    """``records`` maps a member's first coordinate to its record; ``stored``: those already in the store."""
    box = SimpleNamespace(draws=lambda q: {"p": np.asarray(q)}, values=lambda d: d)
    keyed = {q: dict(r, key=se.member_key({"p": np.asarray([q])})) for q, r in records.items()}
    store = _Store({keyed[q]["key"]: keyed[q] for q in stored})
    submitted = []

    def submit(task, chunks, margins):
        submitted.extend(v["p"][0] for chunk in chunks for _, v in chunk)
        return [[keyed[v["p"][0]] for _, v in chunk] for chunk in chunks]

    task = SimpleNamespace(base=SimpleNamespace(t_final=10.0))
    ev = se.Evaluator(box, se.OBJECTIVES[objective], task, store, submit, chunk_size=2)
    return ev, submitted, store


def test_the_evaluator_keeps_the_least_cost_first_on_ties_and_the_first_failure():
    recs = {0.1: _rec(dist=0.5), 0.2: _rec(dist=0.2), 0.3: _rec(dist=0.2), 0.4: _rec("error"),
            0.5: _rec(dist=0.9, band=True), 0.6: _rec("band_left", dist=0.8, t_end=5.0)}
    ev, _, _ = _evaluator(recs)
    costs = ev.evaluate([[q] for q in recs])
    # by hand: 0.5, 0.2, 0.2, NOT_A_MEMBER, 0.9, 0.8 - 0.5 = 0.3
    assert costs == pytest.approx([0.5, 0.2, 0.2, se.NOT_A_MEMBER, 0.9, 0.3])
    assert ev.best[0] == pytest.approx(0.2) and float(ev.best[1][0]) == 0.2  # the first of the tie
    assert float(ev.failure_q[0]) == 0.5  # the first failing record (band violation), not the stopped one
    assert ev.not_members == 1
    # running worst (least distance): 0.5, 0.2, 0.2, 0.2 (the error is no member), 0.2, 0.2
    assert ev.convergence() == pytest.approx([0.5, 0.2, 0.2, 0.2, 0.2, 0.2])
    assert math.isnan(ev.history[3])


def test_the_running_worst_of_a_max_objective_rises_only():
    recs = {0.1: _rec(late=0.3), 0.2: _rec(late=0.1), 0.3: _rec(late=0.7), 0.4: _rec(late=0.5)}
    ev, _, _ = _evaluator(recs, objective="tracking_error")
    ev.evaluate([[q] for q in recs])
    assert ev.convergence() == pytest.approx([0.3, 0.3, 0.7, 0.7])
    assert float(ev.best[1][0]) == 0.3  # least cost = largest error


def test_stored_members_are_read_and_a_repeated_member_is_submitted_once():
    recs = {0.1: _rec(dist=0.5), 0.2: _rec(dist=0.3), 0.3: _rec(dist=0.1)}
    ev, submitted, store = _evaluator(recs, stored=(0.2,))
    costs = ev.evaluate([[0.1], [0.2], [0.1], [0.3]])
    assert costs == pytest.approx([0.5, 0.3, 0.5, 0.1])  # the same as evaluating every point anew
    assert sorted(submitted) == [0.1, 0.3]  # the stored one not recomputed, the repeated one once
    assert ev.new == 2 and len(store.written) == 2
    submitted.clear()
    ev.evaluate([[0.3]])
    assert submitted == [0.3]  # no cache but the store (this stand-in keeps no writes): a miss again


def test_the_worst_comparison_sample_is_the_first_of_the_worst_by_the_objective_sense():
    from kkv_analysis.studies.worst_case.study import _worst_sample

    recs = [dict(_rec(dist=d, late=e), index=i)
            for i, (d, e) in enumerate([(0.5, 0.2), (0.2, 0.9), (0.2, 0.9), (math.nan, 0.1), (0.7, 0.3)])]
    recs.append(dict(_rec("error"), index=5))
    # band distance (least is worst): 0.2 first at index 1; 4 samples have a finite value (NaN and error out)
    assert _worst_sample(se.OBJECTIVES["band_distance"], recs) == (0.2, 1, 4)
    # tracking error (largest is worst): 0.9 first at index 1; 5 values (the NaN distance does not matter here)
    assert _worst_sample(se.OBJECTIVES["tracking_error"], recs) == (0.9, 1, 5)
    assert _worst_sample(se.OBJECTIVES["band_distance"], recs[5:]) == (None, None, 0)

"""The DOBC baseline: a nonlinear disturbance observer and backstepping (:mod:`kkv_analysis.blocks.dobc`).

The comparator of the paper's Sec. 4, which names it only: our law is the
proposed backstepping minus its novel parts (no output mapping, network or
adaptation). Its parameters are the ``Scenario`` sections ``ndo``
(:class:`~kkv_analysis.blocks.ndo.NDOParams`) and ``dobc``
(:class:`~kkv_analysis.blocks.dobc.DOBCParams`); its gain rule ``"matched"``
derives them from the proposed law's (:func:`matched`); its compiled kernels
are the engine's ``"dobc"`` set, reading :class:`.packing.DobcPack`.
"""

from __future__ import annotations

import dataclasses

from ...blocks.dobc import DOBCParams, dobc_law, make_dobc
from ...blocks.ndo import NDO_STATE_LAYOUT, NDOParams, make_ndo, ndo_initial_state
from ..record import ControlMethod, MethodProse, register
from . import packing, prose

__all__ = ["DOBC", "matched"]


def matched(scenario):
    """The DOBC gains from the proposed law's (DOBCParams.matched_to) and the NDO bandwidth L = k_omega + 3/4."""
    cp = scenario.controller
    return dataclasses.replace(scenario, dobc=DOBCParams.matched_to(cp),
                               ndo=dataclasses.replace(scenario.ndo, L=cp.k_omega + 0.75))


def _dobc_gains(scenario) -> tuple[float, float, float, float, float]:
    c = scenario.dobc  # in angles: coupling 1
    return c.k_xi, c.k_xi0, c.k_omega, c.k_3, 1.0


DOBC = register(ControlMethod(
    name="dobc",
    doc="nonlinear disturbance observer + backstepping (no output mapping, network or adaptation)",
    controller_section="dobc", observer_section="ndo",
    controller_class=DOBCParams, observer_class=NDOParams,
    make_controller=make_dobc, make_observer=make_ndo,
    observer_state_layout=NDO_STATE_LAYOUT,
    law=dobc_law,
    observer_initial=ndo_initial_state,
    controller_initial=lambda scenario: {},
    trim_controller=lambda scenario, xi: {},
    trim_observer=None,
    stops_at_band=False,  # the law is defined outside the band: violations are measured
    fd_bias=lambda scenario, eps: 0.0,  # the NDO is smooth
    error_gains=_dobc_gains,
    matched=matched,
    kernel="dobc",
    pack=packing.pack, pack_class=packing.DobcPack,
    prose=MethodProse(baseline=prose.BASELINE, gain_rule=prose.gain_rule, rests_on=prose.rests_on),
))

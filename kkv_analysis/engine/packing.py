"""Flatten a :class:`~kkv_analysis.scenario.Scenario` into the argument of the fused kernels.

numba cannot take the frozen parameter dataclasses, so the engine passes one
named tuple of float arrays, scalars and layout offsets, :data:`PACK_FIELDS`
(a :class:`ProposedPack`). The kernels read it by field name (``P.J``,
``P.act_code``), so its order is declared here only. Every value comes from
the same cached views the python-control blocks use
(``PlantParams.arrays``, ``ControllerParams.gains``, ...), so the two paths
cannot read different numbers. The tuple's numba type depends only on the
loop structure (the RBF node count fixes an array length, not a type), so
one compilation serves every scenario.

The offsets come from the declared layouts (:mod:`kkv_analysis.blocks.layout`):
``blocks`` holds the start of each block's states in the closed-loop state
(blocks in :data:`kkv_analysis.closed_loop.BLOCK_ORDER`) and the total,
``ctrl_starts`` the controller's field starts
(``ControllerParams.state_layout.starts``), ``u_lo``/``u_hi`` the absolute
bounds of the controller's state ``u``.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np

from ..blocks.kinematics import MODEL_SIGN
from ..closed_loop import loop_layout
from ..scenario import Scenario

__all__ = ["PACK_FIELDS", "ProposedPack", "pack_scenario", "state_size", "layout_fields"]

PACK_FIELDS = (
    # plant (plant_rhs)
    "J", "J_true", "dG", "A_h", "B_h", "d_bias", "d_amp", "d_phase", "plant_coeffs",
    # actuator map (shared by plant, observer and controller, as in ClosedLoop.params_for)
    "act_code", "act_a", "act_b",
    # observer: gains, sign smoothing, nominal inertia, model sign
    "obs_k_d", "obs_k_p1", "obs_k_p2", "obs_eps", "obs_J", "obs_sign",
    # controller: gains (GAIN_ORDER), nominal inertia, model sign, RBF centres and width
    "gains", "ctrl_J", "ctrl_sign", "centers", "width",
    # reference
    "offset", "amplitude", "period", "band", "prefiltered", "wn", "zeta",
    # layout offsets (from the declared layouts)
    "blocks", "ctrl_starts", "u_lo", "u_hi",
)

#: the proposed law's pack (numba reads it as a named tuple: one type per loop structure)
ProposedPack = namedtuple("ProposedPack", PACK_FIELDS)


def _f64(a) -> np.ndarray:
    return np.ascontiguousarray(np.asarray(a, dtype=np.float64))


def plant_fields(scenario: Scenario) -> dict:
    """Plant, actuator and reference values (the part every method's pack shares)."""
    pa = scenario.plant.arrays
    act = scenario.actuator
    ref = scenario.reference
    return dict(
        J=_f64(pa.J), J_true=_f64(pa.J_true), dG=_f64(pa.dG), A_h=_f64(pa.A_h), B_h=_f64(pa.B_h),
        d_bias=_f64(pa.d_bias), d_amp=_f64(pa.d_amp), d_phase=_f64(pa.d_phase), plant_coeffs=_f64(pa.coeffs),
        act_code=int(act.code), act_a=float(act.a), act_b=float(act.b),
        offset=_f64(ref.offset), amplitude=_f64(ref.amplitude), period=_f64(ref.period), band=_f64(ref.band),
        prefiltered=ref.prefilter != "none", wn=float(ref.natural_frequency), zeta=float(ref.damping),
    )


def layout_fields(scenario: Scenario) -> dict:
    """The layout offsets of ``scenario``'s loop (block starts, the controller's fields, u)."""
    lay = loop_layout(scenario)
    u = lay.slice("controller", "u")
    return dict(
        blocks=np.ascontiguousarray(lay.blocks.starts, dtype=np.int64),
        ctrl_starts=np.ascontiguousarray(lay.block("controller").starts, dtype=np.int64),
        u_lo=int(u.start), u_hi=int(u.stop),
    )


def pack_scenario(scenario: Scenario) -> ProposedPack:
    """The :class:`ProposedPack` for ``scenario`` (float64 arrays, floats, ints, bool)."""
    ob = scenario.observer
    cp = scenario.controller
    return ProposedPack(
        **plant_fields(scenario),
        obs_k_d=float(ob.k_d), obs_k_p1=float(ob.k_p1), obs_k_p2=float(ob.k_p2), obs_eps=float(ob.sign_smoothing),
        obs_J=_f64(ob.J), obs_sign=float(MODEL_SIGN[ob.model]),
        gains=_f64(cp.gains), ctrl_J=_f64(cp.J), ctrl_sign=float(MODEL_SIGN[cp.model]), centers=_f64(cp.rbf.centers),
        width=float(cp.rbf.width),
        **layout_fields(scenario),
    )


def state_size(scenario: Scenario) -> int:
    """Length of the closed-loop state vector of ``scenario``."""
    return loop_layout(scenario).size

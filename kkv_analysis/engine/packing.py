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

The DOBC baseline has its own pack, :class:`DobcPack` (:data:`DOBC_PACK_FIELDS`);
:data:`PACKERS` maps a method record's ``kernel`` name to its pack function.

The offsets come from the declared layouts (:mod:`kkv_analysis.blocks.layout`):
``plant_lo``/``plant_hi``, ``obs_*``, ``ctrl_*``, ``ref_*`` bound each block's
states in the closed-loop state (ints, so the kernels take one view per
signal), ``ctrl_starts`` the controller's field starts
(``ControllerParams.state_layout.starts``), ``u_lo``/``u_hi`` the absolute
bounds of the controller's state ``u``.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np

from ..blocks.kinematics import MODEL_SIGN
from ..closed_loop import BLOCK_ORDER, loop_layout
from ..methods import method_of
from ..scenario import Scenario

__all__ = ["PACK_FIELDS", "DOBC_PACK_FIELDS", "ProposedPack", "DobcPack", "PACKERS", "pack_scenario",
           "pack_proposed", "pack_dobc", "state_size", "layout_fields"]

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
    "plant_lo", "plant_hi", "obs_lo", "obs_hi", "ctrl_lo", "ctrl_hi", "ref_lo", "ref_hi", "ctrl_starts",
    "u_lo", "u_hi",
    # checks of the method's record
    "band_stop",
)

#: the proposed law's pack (numba reads it as a named tuple: one type per loop structure)
ProposedPack = namedtuple("ProposedPack", PACK_FIELDS)

_SHARED = (
    "J", "J_true", "dG", "A_h", "B_h", "d_bias", "d_amp", "d_phase", "plant_coeffs", "act_code", "act_a", "act_b",
    "offset", "amplitude", "period", "band", "prefiltered", "wn", "zeta",
)
DOBC_PACK_FIELDS = _SHARED + (
    # NDO: bandwidth, nominal inertia, model sign
    "ndo_L", "ndo_J", "ndo_sign",
    # DOBC law: gains (DOBC_GAIN_ORDER), nominal inertia, model sign
    "dobc_gains", "dobc_J", "dobc_sign",
    "plant_lo", "plant_hi", "obs_lo", "obs_hi", "ctrl_lo", "ctrl_hi", "ref_lo", "ref_hi", "u_lo", "u_hi",
    "band_stop",
)
#: the DOBC baseline's pack
DobcPack = namedtuple("DobcPack", DOBC_PACK_FIELDS)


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
    """The layout offsets of ``scenario``'s loop (block starts, u) and the record's checks."""
    lay = loop_layout(scenario)
    u = lay.slice("controller", "u")
    out = {}
    for block, key in zip(BLOCK_ORDER, ("plant", "obs", "ctrl", "ref")):
        out[f"{key}_lo"], out[f"{key}_hi"] = (int(i) for i in lay.blocks.bounds(block))
    return dict(out, u_lo=int(u.start), u_hi=int(u.stop), band_stop=bool(method_of(scenario).stops_at_band))


def pack_proposed(scenario: Scenario) -> ProposedPack:
    """The :class:`ProposedPack` for ``scenario`` (float64 arrays, floats, ints, bool)."""
    ob = scenario.observer
    cp = scenario.controller
    return ProposedPack(
        **plant_fields(scenario),
        obs_k_d=float(ob.k_d), obs_k_p1=float(ob.k_p1), obs_k_p2=float(ob.k_p2), obs_eps=float(ob.sign_smoothing),
        obs_J=_f64(ob.J), obs_sign=float(MODEL_SIGN[ob.model]),
        gains=_f64(cp.gains), ctrl_J=_f64(cp.J), ctrl_sign=float(MODEL_SIGN[cp.model]), centers=_f64(cp.rbf.centers),
        width=float(cp.rbf.width),
        ctrl_starts=np.ascontiguousarray(cp.state_layout.starts, dtype=np.int64),
        **layout_fields(scenario),
    )


def pack_dobc(scenario: Scenario) -> DobcPack:
    """The :class:`DobcPack` for ``scenario``."""
    shared = plant_fields(scenario)
    nd, dp = scenario.ndo, scenario.dobc
    return DobcPack(
        **{k: shared[k] for k in _SHARED},
        ndo_L=float(nd.L), ndo_J=_f64(nd.J), ndo_sign=float(MODEL_SIGN[nd.model]),
        dobc_gains=_f64(dp.gains), dobc_J=_f64(dp.J), dobc_sign=float(MODEL_SIGN[dp.model]),
        **layout_fields(scenario),
    )


#: the compiled kernels by name (``ControlMethod.kernel``): the pack function of each
PACKERS = {"proposed": pack_proposed, "dobc": pack_dobc}


def pack_scenario(scenario: Scenario):
    """The pack of ``scenario``'s method (:data:`PACKERS` by the record's ``kernel``)."""
    kernel = method_of(scenario).kernel
    if kernel not in PACKERS:
        raise KeyError(f"method {scenario.method!r} has no compiled kernel (kernels: {sorted(PACKERS)})")
    return PACKERS[kernel](scenario)


def state_size(scenario: Scenario) -> int:
    """Length of the closed-loop state vector of ``scenario``."""
    return loop_layout(scenario).size

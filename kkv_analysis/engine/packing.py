"""Flatten a :class:`~kkv_analysis.scenario.Scenario` into the argument of the fused kernels.

numba cannot take the frozen parameter dataclasses, so the engine passes one
named tuple of parameter values, scalars and layout offsets, :data:`PACK_FIELDS`
(a :class:`ProposedPack`). Every fixed-size vector or matrix (inertias, gains,
Delta G, the plant's coefficients, the reference's values, the controller's
field starts) is a tuple of floats (nested row by row for a matrix, indexed
``dG[i][j]``): numba passes a tuple by value, so reading it costs no atomic
reference count in the right-hand side (an array field costs an increment
and a decrement per evaluation, since its live range spans the kernels'
branches and loops, where numba's reference count pruning cannot reach it).
Only the RBF centres, whose row count is the node count m, stay an array.
The kernels read the pack by field name (``P.J``, ``P.act_code``), so its
order is declared here only. Every value comes from
the same cached views the python-control blocks use
(``PlantParams.arrays``, ``ControllerParams.gains``, ...), so the two paths
cannot read different numbers. The tuple's numba type depends only on the
loop structure (the RBF node count fixes an array length, not a type), so
one compilation serves every scenario.

The DOBC baseline has its own pack, :class:`DobcPack` (:data:`DOBC_PACK_FIELDS`);
:data:`PACKERS` maps a method record's ``kernel`` name to its pack function.

The offsets come from the declared layouts (:mod:`kkv_analysis.blocks.layout`):
``plant_lo``/``plant_hi``, ``obs_*``, ``ctrl_*``, ``ref_*`` bound each block's
states in the closed-loop state (ints: the kernels take the whole state and
these offsets), ``ctrl_starts`` the controller's field starts
(``ControllerParams.state_layout.starts``, as a tuple of ints), ``u_lo``/``u_hi`` the absolute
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


def _values(a) -> tuple:
    """The float64 values of a 1-D or 2-D array as a tuple of floats (of rows, for a matrix)."""
    a = np.asarray(a, dtype=np.float64)
    if a.ndim == 1:
        return tuple(a.tolist())
    if a.ndim == 2:
        return tuple(map(tuple, a.tolist()))
    raise ValueError(f"_values: a must be 1-D or 2-D; got shape {a.shape}")


def plant_fields(scenario: Scenario) -> dict:
    """Plant, actuator and reference values (the part every method's pack shares)."""
    pa = scenario.plant.arrays
    act = scenario.actuator
    ref = scenario.reference
    return dict(
        J=_values(pa.J), J_true=_values(pa.J_true), dG=_values(pa.dG), A_h=_values(pa.A_h), B_h=_values(pa.B_h),
        d_bias=_values(pa.d_bias), d_amp=_values(pa.d_amp), d_phase=_values(pa.d_phase),
        plant_coeffs=_values(pa.coeffs), act_code=int(act.code), act_a=float(act.a), act_b=float(act.b),
        offset=_values(ref.offset), amplitude=_values(ref.amplitude), period=_values(ref.period),
        band=_values(ref.band),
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
    """The :class:`ProposedPack` for ``scenario`` (tuples of floats, the centres' float64 array, floats, ints,
    bool)."""
    ob = scenario.observer
    cp = scenario.controller
    return ProposedPack(
        **plant_fields(scenario),
        obs_k_d=float(ob.k_d), obs_k_p1=float(ob.k_p1), obs_k_p2=float(ob.k_p2), obs_eps=float(ob.sign_smoothing),
        obs_J=_values(ob.J), obs_sign=float(MODEL_SIGN[ob.model]),
        gains=_values(cp.gains), ctrl_J=_values(cp.J), ctrl_sign=float(MODEL_SIGN[cp.model]),
        centers=_f64(cp.rbf.centers), width=float(cp.rbf.width),
        ctrl_starts=tuple(int(i) for i in cp.state_layout.starts),
        **layout_fields(scenario),
    )


def pack_dobc(scenario: Scenario) -> DobcPack:
    """The :class:`DobcPack` for ``scenario``."""
    shared = plant_fields(scenario)
    nd, dp = scenario.ndo, scenario.dobc
    return DobcPack(
        **{k: shared[k] for k in _SHARED},
        ndo_L=float(nd.L), ndo_J=_values(nd.J), ndo_sign=float(MODEL_SIGN[nd.model]),
        dobc_gains=_values(dp.gains), dobc_J=_values(dp.J), dobc_sign=float(MODEL_SIGN[dp.model]),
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

"""Flatten a :class:`~kkv_analysis.scenario.Scenario` into the argument of the fused kernels, its method's pack.

numba cannot take the frozen parameter dataclasses, so the engine passes one
named tuple of parameter values, scalars and layout offsets (a *pack*, see
:mod:`kkv_analysis.methods.packs`). Every pack holds the values every method
shares (:func:`shared_fields`: the plant, actuator and reference values, the
layout offsets and the record's checks); the method's record adds its own
(``ControlMethod.pack``, in the method's package), so the engine's packing is
built from the registry and names no method. Every value comes from the same
cached views the python-control blocks use (``PlantParams.arrays``,
``ReferenceParams``, the loop layout), so the two paths cannot read different
numbers.

The offsets come from the declared layouts (:mod:`kkv_analysis.blocks.layout`):
``plant_lo``/``plant_hi``, ``obs_*``, ``ctrl_*``, ``ref_*`` bound each block's
states in the closed-loop state (ints: the kernels take the whole state and
these offsets), ``u_lo``/``u_hi`` the absolute bounds of the controller's
state ``u``.
"""

from __future__ import annotations

import numpy as np

from ..blocks.plant import PLANT_INPUT_LAYOUT
from ..closed_loop import BLOCK_ORDER, loop_layout
from ..methods import method_of
from ..methods.packs import LAYOUT_FIELDS, SHARED_FIELDS, float_tuple
from ..scenario import Scenario

__all__ = ["pack_scenario", "shared_fields", "plant_fields", "delay_fields", "layout_fields", "state_size"]


def plant_fields(scenario: Scenario) -> dict:
    """Plant, actuator and reference values (:data:`~kkv_analysis.methods.packs.SHARED_FIELDS`)."""
    pa = scenario.plant.arrays
    act = scenario.actuator
    ref = scenario.reference
    return dict(
        J=float_tuple(pa.J), J_true=float_tuple(pa.J_true), dG=float_tuple(pa.dG), A_h=float_tuple(pa.A_h),
        B_h=float_tuple(pa.B_h), d_bias=float_tuple(pa.d_bias), d_amp=float_tuple(pa.d_amp),
        d_phase=float_tuple(pa.d_phase), plant_coeffs=float_tuple(pa.coeffs), act_code=int(act.code),
        act_a=float(act.a), act_b=float(act.b),
        offset=float_tuple(ref.offset), amplitude=float_tuple(ref.amplitude), period=float_tuple(ref.period),
        band=float_tuple(ref.band),
        prefiltered=ref.prefilter != "none", wn=float(ref.natural_frequency), zeta=float(ref.damping),
        **delay_fields(scenario),
        torque_limit=float_tuple(scenario.hardware.torque_limit_nm), torque_limited=scenario.hardware.torque_limited,
        sample_period=float(scenario.hardware.sample_period_s),
    )


def delay_fields(scenario: Scenario, history=None) -> dict:
    """The input delay [s] and its history's arrays (:class:`~kkv_analysis.blocks.input_delay.InputHistory`;
    None: placeholders of one entry, which the kernels never read without a delay)."""
    if history is None:
        n = PLANT_INPUT_LAYOUT.size
        return dict(in_delay=float(scenario.hardware.input_delay_s), hist_t=np.zeros(1), hist_y=np.zeros((1, 2 * n)),
                    hist_n=np.zeros(1, dtype=np.int64))
    return dict(in_delay=float(history.delay), hist_t=history.t, hist_y=history.y, hist_n=history.n_entries)


def layout_fields(scenario: Scenario) -> dict:
    """The layout offsets of ``scenario``'s loop (block starts, u) and the record's checks
    (:data:`~kkv_analysis.methods.packs.LAYOUT_FIELDS`)."""
    lay = loop_layout(scenario)
    u = lay.slice("controller", "u")
    out = {}
    for block, key in zip(BLOCK_ORDER, ("plant", "obs", "ctrl", "ref")):
        out[f"{key}_lo"], out[f"{key}_hi"] = (int(i) for i in lay.blocks.bounds(block))
    return dict(out, u_lo=int(u.start), u_hi=int(u.stop), band_stop=bool(method_of(scenario).stops_at_band))


def shared_fields(scenario: Scenario) -> dict:
    """The fields every method's pack holds, in the order :data:`SHARED_FIELDS` + :data:`LAYOUT_FIELDS`."""
    out = {**plant_fields(scenario), **layout_fields(scenario)}
    assert tuple(out) == SHARED_FIELDS + LAYOUT_FIELDS, "methods.packs declares the shared fields in this order"
    return out


def pack_scenario(scenario: Scenario):
    """The pack of ``scenario``'s method: its record's ``pack`` on :func:`shared_fields`."""
    method = method_of(scenario)
    if method.pack is None:
        raise KeyError(f"method {scenario.method!r} has no compiled kernel (kernel = None: interconnect engine only)")
    return method.pack(scenario, shared_fields(scenario))


def state_size(scenario: Scenario) -> int:
    """Length of the closed-loop state vector of ``scenario``."""
    return loop_layout(scenario).size

"""The pack of the proposed law's compiled kernels (:class:`ProposedPack`): STDO (46) and law (20)-(62).

See :mod:`kkv_analysis.methods.packs` for what a pack is. Every value comes
from the same cached views the python-control blocks use
(``ObserverParams``, ``ControllerParams.gains``, ``ControllerParams.rbf``),
so the two engines cannot read different numbers. The tuple's numba type
depends only on the loop structure (the RBF node count fixes an array
length, not a type), so one compilation serves every scenario.
"""

from __future__ import annotations

from collections import namedtuple
from typing import Any, Mapping

from ...blocks.kinematics import MODEL_SIGN
from ..packs import LAYOUT_FIELDS, SHARED_FIELDS, float_array, float_tuple

__all__ = ["OWN_FIELDS", "ProposedPack", "pack"]

OWN_FIELDS = (
    # observer: gains, sign smoothing, nominal inertia, model sign
    "obs_k_d", "obs_k_p1", "obs_k_p2", "obs_eps", "obs_J", "obs_sign",
    # controller: gains (GAIN_ORDER), nominal inertia, model sign, RBF centres and width, field starts
    "gains", "ctrl_J", "ctrl_sign", "centers", "width", "ctrl_starts",
)

#: the proposed law's pack (numba reads it as a named tuple: one type per loop structure)
ProposedPack = namedtuple("ProposedPack", SHARED_FIELDS + OWN_FIELDS + LAYOUT_FIELDS)


def pack(scenario: Any, shared: Mapping[str, Any]) -> ProposedPack:
    """The :class:`ProposedPack` of ``scenario``: ``shared`` and the STDO's and the law's values (tuples of floats,
    the centres' float64 array, floats, ints, ``ctrl_starts`` the controller's field starts
    ``ControllerParams.state_layout.starts``)."""
    ob = scenario.observer
    cp = scenario.controller
    return ProposedPack(
        **shared,
        obs_k_d=float(ob.k_d), obs_k_p1=float(ob.k_p1), obs_k_p2=float(ob.k_p2), obs_eps=float(ob.sign_smoothing),
        obs_J=float_tuple(ob.J), obs_sign=float(MODEL_SIGN[ob.model]),
        gains=float_tuple(cp.gains), ctrl_J=float_tuple(cp.J), ctrl_sign=float(MODEL_SIGN[cp.model]),
        centers=float_array(cp.rbf.centers), width=float(cp.rbf.width),
        ctrl_starts=tuple(int(i) for i in cp.state_layout.starts),
    )

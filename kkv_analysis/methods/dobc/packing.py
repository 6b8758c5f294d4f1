"""The pack of the DOBC baseline's compiled kernels (:class:`DobcPack`): the NDO and the backstepping law.

See :mod:`kkv_analysis.methods.packs` for what a pack is; every value comes
from the same parameter objects the python-control blocks read.
"""

from __future__ import annotations

from collections import namedtuple
from typing import Any, Mapping

from ...blocks.kinematics import MODEL_SIGN
from ..packs import LAYOUT_FIELDS, SHARED_FIELDS, float_tuple

__all__ = ["OWN_FIELDS", "DobcPack", "pack"]

OWN_FIELDS = (
    # NDO: bandwidth, nominal inertia, model sign
    "ndo_L", "ndo_J", "ndo_sign",
    # DOBC law: gains (DOBC_GAIN_ORDER), nominal inertia, model sign
    "dobc_gains", "dobc_J", "dobc_sign",
)

#: the DOBC baseline's pack
DobcPack = namedtuple("DobcPack", SHARED_FIELDS + OWN_FIELDS + LAYOUT_FIELDS)


def pack(scenario: Any, shared: Mapping[str, Any]) -> DobcPack:
    """The :class:`DobcPack` of ``scenario``: ``shared`` and the NDO's and the DOBC law's values."""
    nd, dp = scenario.ndo, scenario.dobc
    return DobcPack(
        **shared,
        ndo_L=float(nd.L), ndo_J=float_tuple(nd.J), ndo_sign=float(MODEL_SIGN[nd.model]),
        dobc_gains=float_tuple(dp.gains), dobc_J=float_tuple(dp.J), dobc_sign=float(MODEL_SIGN[dp.model]),
    )

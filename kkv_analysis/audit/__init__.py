"""Audit of the stability proof of Ning et al. (2023): lemmas, assumptions, derivation steps, LMIs.

Every check returns an :class:`~.items.AuditItem` with the paper's number as
its id, the claim in words, the method, the evidence (numbers, the worst
case and where), one of the verdicts of :data:`~.items.VERDICTS` and the
evidence grade (:mod:`kkv_analysis.evidence`) saying how it was established.

The certifiers behind the ``proven`` and ``counterexample`` grades are public, for a user's own statements
(:mod:`.certifiers`): :func:`certify` (``f(x) <= 0`` over a box by interval branch-and-bound, ``f`` written
with the interval-aware functions of :data:`iv`), :func:`check_identity` (two expressions identical, by
sympy), :func:`enclose_root` (interval Newton) and :func:`check_positive_definite` (exact rational LDL^T);
:func:`find_decrease` and :func:`verify_decrease` (:mod:`.sos`) prove a decrease condition
``V' <= -gamma V + mu |w|^2`` by a sum-of-squares certificate checked in exact rationals.
"""

from .certifiers import (
    CertifyError,
    CertifyResult,
    IdentityResult,
    PositiveDefiniteResult,
    RootEnclosure,
    certify,
    check_identity,
    check_positive_definite,
    enclose_root,
    iv,
)
from .items import VERDICTS, AuditItem
from .sos import DecreaseAnswer, DecreaseCheck, find_decrease, verify_decrease

__all__ = ["AuditItem", "VERDICTS", "CertifyError", "CertifyResult", "IdentityResult", "PositiveDefiniteResult",
           "RootEnclosure", "certify", "check_identity", "check_positive_definite", "enclose_root", "iv",
           "DecreaseAnswer", "DecreaseCheck", "find_decrease", "verify_decrease"]

"""The control methods, as data: the registry of :class:`ControlMethod` records, one package per method.

A method is one package, ``kkv_analysis/methods/<name>/``: its record
(blocks, parameter sections, initial state, trim start, checks, gain rule),
the pack of its compiled kernels (``packing.py``) and what the reports say
about it (``prose.py``); importing the package registers the record in
:data:`METHODS`. The loop, the engine, the trim and the studies read every
method through its record (:func:`method_of`), and nothing outside a
method's package branches on its name. The built-in methods:

* ``"proposed"`` (:mod:`.proposed`): the STDO (46) and the law (20)-(62) of
  the paper.
* ``"dobc"`` (:mod:`.dobc`): the DOBC baseline, NDO + backstepping.

``docs/extending.md`` ("Add a control method") gives the recipe for another.
"""

from __future__ import annotations

from .record import METHODS, ControlMethod, MethodProse, method_of, register
from . import proposed, dobc  # noqa: E402,F401  (the built-in methods, registered on import, in this order)

__all__ = ["ControlMethod", "MethodProse", "METHODS", "method_of", "register"]

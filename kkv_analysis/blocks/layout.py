"""Signal and state layouts, declared once per block.

A :class:`Layout` is an ordered tuple of named :class:`Field` s (name,
shape, unit, doc). Each block module declares the layout of its states,
inputs and outputs once; everything positional is derived from it:

* the python-control labels (:meth:`Layout.labels`: ``xi[0]``, ``dG[1,2]``,
  ``eta``), with which the blocks are built and wired by name;
* Python slices by name (:meth:`Layout.slice`, :attr:`Layout.slices`);
* integer offsets for the compiled kernels: :meth:`Layout.bounds` (a
  ``(start, stop)`` pair of ints that numba freezes as a constant when it is
  a module global) and :attr:`Layout.starts` (an int64 array of the field
  starts and the total size, for layouts whose sizes are only known at run
  time, e.g. the controller's, which depends on the number of RBF nodes m;
  :meth:`Layout.position` gives a field's index into it, which does not
  depend on the sizes).

``tests/test_layouts.py`` checks every layout against the built blocks' and
the interconnect's own names, in order.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

__all__ = ["Field", "Layout"]


@dataclass(frozen=True)
class Field:
    """One named part of a signal or state vector.

    ``shape`` () is a scalar (label ``name``), (n,) a vector (``name[i]``),
    (n, k) a row-major matrix (``name[i,j]``).
    """

    name: str
    shape: tuple[int, ...] = (3,)
    unit: str = ""
    doc: str = ""

    def __post_init__(self):
        if not self.name.isidentifier():
            raise ValueError(f"Field.name must be an identifier; got {self.name!r}")
        if len(self.shape) > 2 or any(not isinstance(n, int) or n < 0 for n in self.shape):
            raise ValueError(f"Field {self.name!r}: shape must be (), (n,) or (n, k) of ints >= 0; got {self.shape!r}")

    @property
    def size(self) -> int:
        return math.prod(self.shape)

    def labels(self, prefix: str = "") -> list[str]:
        """python-control labels of the field's elements, row-major."""
        n = prefix + self.name
        if self.shape == ():
            return [n]
        if len(self.shape) == 1:
            return [f"{n}[{i}]" for i in range(self.shape[0])]
        return [f"{n}[{i},{j}]" for i in range(self.shape[0]) for j in range(self.shape[1])]


@dataclass(frozen=True)
class Layout:
    """An ordered vector of named fields (a block's states, inputs or outputs)."""

    fields: tuple[Field, ...]

    def __post_init__(self):
        names = [f.name for f in self.fields]
        if len(set(names)) != len(names):
            raise ValueError(f"Layout: field names must be unique; got {names}")

    @classmethod
    def of(cls, *fields: Field) -> Layout:
        return cls(tuple(fields))

    def __add__(self, other: Layout) -> Layout:
        return Layout(self.fields + other.fields)

    def __contains__(self, name: str) -> bool:
        return name in self.slices

    def __len__(self) -> int:
        return len(self.fields)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(f.name for f in self.fields)

    @cached_property
    def size(self) -> int:
        return sum(f.size for f in self.fields)

    def labels(self, prefix: str = "") -> list[str]:
        """Every element's python-control label, in order (``prefix`` before each field name)."""
        return [lab for f in self.fields for lab in f.labels(prefix)]

    @cached_property
    def slices(self) -> dict[str, slice]:
        """Python slice of each field, by name."""
        out, k = {}, 0
        for f in self.fields:
            out[f.name] = slice(k, k + f.size)
            k += f.size
        return out

    def field(self, name: str) -> Field:
        return self.fields[self.position(name)]

    def slice(self, name: str) -> slice:
        try:
            return self.slices[name]
        except KeyError:
            raise KeyError(f"no field {name!r} in this layout; fields: {list(self.names)}") from None

    def start(self, name: str) -> int:
        return self.slice(name).start

    def bounds(self, name: str) -> tuple[int, int]:
        """``(start, stop)`` of a field, as ints (a numba constant when kept as a module global)."""
        s = self.slice(name)
        return s.start, s.stop

    def position(self, name: str) -> int:
        """Index of the field in the layout (and into :attr:`starts`)."""
        try:
            return self.names.index(name)
        except ValueError:
            raise KeyError(f"no field {name!r} in this layout; fields: {list(self.names)}") from None

    @cached_property
    def starts(self) -> np.ndarray:
        """int64 array: the start of each field, then the total size (for the kernels)."""
        out = [0]
        for f in self.fields:
            out.append(out[-1] + f.size)
        return np.asarray(out, dtype=np.int64)

"""Uncertain LTI systems as linear fractional transformations: real parameters and complex blocks.

python-control has no uncertain systems; this module adds them in its idiom.
An :class:`UncertainSystem` is an upper LFT

.. math::

    \\begin{bmatrix} z \\\\ y \\end{bmatrix} = M \\begin{bmatrix} w \\\\ u \\end{bmatrix},
    \\qquad w = \\Delta z,
    \\qquad \\Delta = \\operatorname{diag}(\\delta_1 I_{r_1}, \\dots, \\Delta_c, \\dots),

with ``M`` a continuous-time :class:`control.StateSpace` whose first inputs are
the ``w`` channels and first outputs the ``z`` channels, and ``Delta`` made of
the uncertain blocks in :attr:`UncertainSystem.blocks`, each with its repeat
count: a real parameter :class:`UReal` appears as a real scalar repeated ``r``
times, a :class:`ComplexBlock` as one full complex block.

Normalisation (every block is stored normalised: ``|delta| <= 1`` is the box)
-------------------------------------------------------------------------------
* A real parameter ``p`` with nominal ``p0`` strictly inside ``[lo, hi]`` is
  the bilinear (Moebius) function of a normalised ``delta``

  .. math:: p(\\delta) = p_0 + \\frac{a\\,\\delta}{1 + b\\,\\delta},\\qquad
            a = \\frac{2 u l}{u + l},\\quad b = \\frac{l - u}{l + u},

  ``u = hi - p0``, ``l = p0 - lo``. It maps ``delta = -1, 0, 1`` to ``lo, p0,
  hi`` exactly and is increasing on ``|delta| < 1/|b|`` (``|b| < 1``). For a
  symmetric range (``u = l``) it is the affine ``p0 + u delta``. This is the
  normalisation MATLAB's ``ureal`` uses for a nominal off the centre of its
  range (Robust Control Toolbox, "ureal": "the normalised uncertainty ... for
  an asymmetric range"): an affine map could not send both ends to
  ``|delta| = 1`` with ``delta = 0`` at the nominal. The box scaled by ``k``,
  ``|delta| <= k``, is therefore, for ``k < 1/|b|``, the physical interval
  ``[p(-k), p(k)]``; for ``k >= 1/|b|`` it contains the pole of the map (the
  parameter unbounded). As an LFT, ``p = F_u([[-b, 1], [a, p0]], delta)``.
* A :class:`ComplexBlock` of bound ``beta`` is ``Delta = beta Delta_n`` with
  ``||Delta_n||_2 <= 1``; the bound is absorbed into ``M`` (its ``w`` columns
  scaled by ``beta``).

Algebra
-------
Every combination (``+``, ``-``, ``*``, :func:`feedback`,
:func:`uinterconnect`) is done in two exact steps on the realisations: the
systems are appended (states and channels stacked, the channels of one named
block gathered so that the same :class:`UReal` in two places is *one*
parameter repeated, not two), then their external inputs and outputs are
connected by a static map (:func:`_close`, the closed form of the algebraic
loop, an error when it is not well posed). No realisation is reduced, so the
members of the result are exactly the combinations of the members of the
operands; :meth:`UncertainSystem.at` closes the LFT in closed form.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Union

import control
import numpy as np

from kkv_analysis.errors import ParameterError, SimulationTypeError
from kkv_analysis.parameters import shown

__all__ = [
    "LFT_MAX_CHANNELS",
    "QUADRATIC_MAX_CHANNELS",
    "LFT_MAX_STATES",
    "ComplexBlock",
    "UReal",
    "UncertainSystem",
    "feedback",
    "from_parametric",
    "uinterconnect",
    "ultidyn",
    "ureal",
]

#: The documented size limit of an uncertain system: at most this many uncertainty channels (the sum of the
#: repeat counts of the real parameters plus the sizes of the complex blocks) ...
LFT_MAX_CHANNELS = 64
#: The quadratic route alone (:mod:`.robust_quadratic`: one Riccati equation of the states' size and one exact
#: rational check of size ``states + w channels``, no LMI solver) affords more channels: the KKV loop's whole box
#: (46 states; 44 w and 76 z channels: 32 real parameters' channels and a 12 x 44 remainder block) took about
#: 2 CPU seconds on one BLAS thread.
#: :func:`kkv_analysis.linear.robust_stability` allows up to this many when no frequency route is tried.
QUADRATIC_MAX_CHANNELS = 128
#: ... and at most this many states. The robust-stability LMIs (:mod:`.robust`) are of size ``states +
#: channels`` (complex), i.e. a real semidefinite constraint of twice that; past these sizes they are
#: out of reach of an interior-point solver on a workstation in reasonable time.
LFT_MAX_STATES = 96

#: An algebraic loop ``I - X`` counts as not well posed when its computed inverse leaves a residual
#: ``||(I - X) F - I||`` above this (a singular matrix, or one too close to it for its inverse to mean anything).
WELL_POSED_RESIDUAL = 1e-8


def _inverse(IX: np.ndarray, message: str) -> np.ndarray:
    """``IX^-1``, or :class:`ParameterError` with ``message`` when it is singular (a residual test, which
    unlike a condition number does not flag a well-posed loop with large gains)."""
    n = IX.shape[0]
    if n == 0:
        return np.zeros((0, 0), dtype=IX.dtype)
    try:
        F = np.linalg.solve(IX, np.eye(n))
    except np.linalg.LinAlgError:
        raise ParameterError(message) from None
    if not np.all(np.isfinite(F)) or np.linalg.norm(IX @ F - np.eye(n), 1) > WELL_POSED_RESIDUAL:
        raise ParameterError(message)
    return F


def _real(name: str, value: Any, what: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ParameterError(f"{what}: {name} must be a real number; got {shown(value)}")
    value = float(value)
    if not math.isfinite(value):
        raise ParameterError(f"{what}: {name} must be finite; got {value}")
    return value


@dataclass(frozen=True)
class UReal:
    """An uncertain real parameter: ``name``, ``nominal`` strictly inside ``[lo, hi]`` (module docstring).

    Parameters
    ----------
    name : str
        Non-empty; two parameters of one system with the same name are the same parameter.
    nominal, lo, hi : float
        Finite, ``lo < nominal < hi`` (a nominal at an end of its range has no normalisation with
        ``delta = 0`` at the nominal and ``delta = -1, 1`` at the ends).
    """

    name: str
    nominal: float
    lo: float
    hi: float

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name.strip():
            raise ParameterError(f"UReal.name: must be a non-empty string; got {shown(self.name)}")
        what = f"UReal {self.name!r}"
        for attr in ("nominal", "lo", "hi"):
            object.__setattr__(self, attr, _real(attr, getattr(self, attr), what))
        if not self.lo < self.hi:
            raise ParameterError(f"{what}: the range [lo, hi] = [{self.lo!r}, {self.hi!r}] is empty or inverted; "
                                 "expected lo < hi")
        if not self.lo < self.nominal < self.hi:
            raise ParameterError(f"{what}: nominal {self.nominal!r} is outside its range; expected lo < nominal < hi "
                                 f"with [lo, hi] = [{self.lo!r}, {self.hi!r}]")

    @property
    def gain(self) -> float:
        """``a = 2 u l / (u + l)`` of the normalisation (module docstring)."""
        u, l = self.hi - self.nominal, self.nominal - self.lo
        return 2.0 * u * l / (u + l)

    @property
    def skew(self) -> float:
        """``b = (l - u) / (l + u)`` of the normalisation, ``|b| < 1`` (0 for a symmetric range)."""
        u, l = self.hi - self.nominal, self.nominal - self.lo
        return (l - u) / (l + u)

    def value(self, delta: float) -> float:
        """The physical value at the normalised ``delta``: ``p0 + a delta / (1 + b delta)``."""
        return self.nominal + self.gain * delta / (1.0 + self.skew * delta)

    def delta(self, value: float) -> float:
        """The normalised ``delta`` of a physical value (the inverse of :meth:`value`)."""
        dp = float(value) - self.nominal
        return dp / (self.gain - self.skew * dp)

    def range_at(self, k: float) -> tuple[float, float]:
        """The physical interval of the box scaled by ``k`` (``|delta| <= k``), ``(-inf, inf)`` once ``k |b| >= 1``."""
        if k * abs(self.skew) >= 1.0:
            return -math.inf, math.inf
        return self.value(-k), self.value(k)


@dataclass(frozen=True)
class ComplexBlock:
    """A norm-bounded complex full block ``Delta`` (``rows x cols``, ``||Delta||_2 <= bound``): ``w = Delta z``.

    For unmodelled dynamics (MATLAB's ``ultidyn``, here frequency-independent in its bound) and for the
    remainder that encloses a non-affine parameter dependence (:func:`from_parametric`).
    """

    name: str
    rows: int
    cols: int
    bound: float = 1.0

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name.strip():
            raise ParameterError(f"ComplexBlock.name: must be a non-empty string; got {shown(self.name)}")
        for attr in ("rows", "cols"):
            v = getattr(self, attr)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
                raise ParameterError(f"ComplexBlock {self.name!r}: {attr} must be an integer >= 1; got {shown(v)}")
            object.__setattr__(self, attr, int(v))
        b = _real("bound", self.bound, f"ComplexBlock {self.name!r}")
        if not b > 0:
            raise ParameterError(f"ComplexBlock {self.name!r}: bound must be > 0; got {b!r}")
        object.__setattr__(self, "bound", b)


Block = Union[UReal, ComplexBlock]


def _channels(block: Block, count: int) -> tuple[int, int]:
    """(w channels, z channels) of a block with its repeat count."""
    if isinstance(block, UReal):
        return count, count
    return block.rows, block.cols


@dataclass(frozen=True)
class _Parts:
    """The partitioned realisation of an LFT: x' = A x + Bw w + Bu u, z = Cz x + Dzw w + Dzu u, y = Cy x + ..."""

    A: np.ndarray
    Bw: np.ndarray
    Bu: np.ndarray
    Cz: np.ndarray
    Cy: np.ndarray
    Dzw: np.ndarray
    Dzu: np.ndarray
    Dyw: np.ndarray
    Dyu: np.ndarray


@dataclass(frozen=True)
class UncertainSystem:
    """An uncertain continuous-time LTI system held as an upper LFT (module docstring).

    Attributes
    ----------
    M : control.StateSpace
        Inputs ``[w; u]``, outputs ``[z; y]``; the ``w``/``z`` channels of :attr:`blocks` come first, in the
        order of the blocks.
    blocks : tuple of (UReal or ComplexBlock, int)
        Each uncertain block with its repeat count (1 for a complex block); block names are unique.
    input_labels, output_labels : tuple of str
        Names of the external inputs ``u`` and outputs ``y`` (python-control's ``input_labels`` idiom).
    """

    M: control.StateSpace
    blocks: tuple[tuple[Block, int], ...]
    input_labels: tuple[str, ...]
    output_labels: tuple[str, ...]
    _parts: _Parts = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not isinstance(self.M, control.StateSpace):
            raise SimulationTypeError(f"UncertainSystem.M: expected a control.StateSpace; got {type(self.M).__name__}")
        if not control.isctime(self.M):
            raise ParameterError(f"UncertainSystem.M: must be continuous time; got dt={self.M.dt!r}")
        names = [b.name for b, _ in self.blocks]
        if len(set(names)) != len(names):
            raise ParameterError(f"UncertainSystem.blocks: block names must be unique; got {names}")
        nw = sum(_channels(b, r)[0] for b, r in self.blocks)
        nz = sum(_channels(b, r)[1] for b, r in self.blocks)
        nu, ny = len(self.input_labels), len(self.output_labels)
        if self.M.ninputs != nw + nu or self.M.noutputs != nz + ny:
            raise ParameterError(f"UncertainSystem.M: expected {nw} + {nu} inputs and {nz} + {ny} outputs for the "
                                 f"blocks and labels given; got {self.M.ninputs} and {self.M.noutputs}")
        A, B, C, D = (np.asarray(x, dtype=float) for x in (self.M.A, self.M.B, self.M.C, self.M.D))
        n = A.shape[0]
        B = B.reshape(n, nw + nu)
        C = C.reshape(nz + ny, n)
        parts = _Parts(A, B[:, :nw], B[:, nw:], C[:nz], C[nz:], D[:nz, :nw], D[:nz, nw:], D[nz:, :nw], D[nz:, nw:])
        object.__setattr__(self, "_parts", parts)

    # ----------------------------------------------------------------- properties
    @property
    def parts(self) -> _Parts:
        """The realisation partitioned into its ``w``/``u`` inputs and ``z``/``y`` outputs."""
        return self._parts

    @property
    def nstates(self) -> int:
        return self._parts.A.shape[0]

    @property
    def ninputs(self) -> int:
        return len(self.input_labels)

    @property
    def noutputs(self) -> int:
        return len(self.output_labels)

    @property
    def nchannels(self) -> tuple[int, int]:
        """(w channels, z channels) of all blocks."""
        return self._parts.Bw.shape[1], self._parts.Cz.shape[0]

    @property
    def parameters(self) -> dict[str, UReal]:
        """The real parameters by name."""
        return {b.name: b for b, _ in self.blocks if isinstance(b, UReal)}

    @property
    def complex_blocks(self) -> dict[str, ComplexBlock]:
        """The complex blocks by name."""
        return {b.name: b for b, _ in self.blocks if isinstance(b, ComplexBlock)}

    def __repr__(self) -> str:
        blocks = ", ".join(f"{b.name}x{r}" if isinstance(b, UReal) else f"{b.name}[{b.rows}x{b.cols}]"
                           for b, r in self.blocks)
        return (f"UncertainSystem({self.noutputs}x{self.ninputs}, {self.nstates} states, blocks: {blocks or 'none'})")

    # ----------------------------------------------------------------- members
    def delta_matrix(self, deltas: Mapping[str, Any] | None = None) -> np.ndarray:
        """The normalised ``Delta`` (nw x nz) of the given normalised values (a float per real parameter,
        a ``rows x cols`` array per complex block); blocks not named are 0 (nominal)."""
        deltas = dict(deltas or {})
        unknown = sorted(set(deltas) - {b.name for b, _ in self.blocks})
        if unknown:
            raise ParameterError(f"deltas: unknown block {unknown[0]!r}; this system's blocks are "
                                 f"{[b.name for b, _ in self.blocks]}")
        nw, nz = self.nchannels
        is_complex = any(np.iscomplexobj(v) for v in deltas.values())
        Delta = np.zeros((nw, nz), dtype=complex if is_complex else float)
        i = j = 0
        for b, r in self.blocks:
            cw, cz = _channels(b, r)
            if b.name in deltas:
                v = deltas[b.name]
                if isinstance(b, UReal):
                    Delta[i:i + cw, j:j + cz] = float(np.real_if_close(v)) * np.eye(cw) if not np.iscomplexobj(v) \
                        else complex(v) * np.eye(cw)
                else:
                    v = np.asarray(v)
                    if v.shape != (b.rows, b.cols):
                        raise ParameterError(f"deltas[{b.name!r}]: expected a {b.rows} x {b.cols} array; got shape "
                                             f"{v.shape}")
                    Delta[i:i + cw, j:j + cz] = v
            i += cw
            j += cz
        return Delta

    def closed(self, Delta: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(A, B, C, D)`` of ``F_u(M, Delta)`` for a normalised ``Delta`` (nw x nz), exactly:
        ``X = Delta (I - Dzw Delta)^-1`` and ``A + Bw X Cz``, ``Bu + Bw X Dzu``, ``Cy + Dyw X Cz``,
        ``Dyu + Dyw X Dzu``. Raises :class:`ParameterError` when ``I - Dzw Delta`` is singular (the member
        is not well posed: a parameter at the pole of its normalisation)."""
        p = self._parts
        Delta = np.asarray(Delta)
        nz = p.Cz.shape[0]
        X = Delta @ _inverse(np.eye(nz) - p.Dzw @ Delta, "Delta: I - Dzw Delta is singular, the member is not well "
                             "posed (a parameter at the pole of its normalisation, outside any box scaled by k < "
                             "1/|skew|)")
        return (p.A + p.Bw @ X @ p.Cz, p.Bu + p.Bw @ X @ p.Dzu, p.Cy + p.Dyw @ X @ p.Cz, p.Dyu + p.Dyw @ X @ p.Dzu)

    def nominal(self) -> control.StateSpace:
        """The nominal member (every ``delta = 0``): ``(A, Bu, Cy, Dyu)``."""
        p = self._parts
        return self._ss(p.A, p.Bu, p.Cy, p.Dyu)

    def _ss(self, A, B, C, D) -> control.StateSpace:
        return control.ss(A, B, C, D, inputs=list(self.input_labels), outputs=list(self.output_labels))

    def normalised(self, values: Mapping[str, Any]) -> dict[str, Any]:
        """The normalised deltas of physical values (a float per parameter; a ``rows x cols`` array per
        complex block, of norm <= its bound); names must be blocks of this system."""
        if not isinstance(values, Mapping):
            raise SimulationTypeError(f"values: expected a mapping of block name to value; got {shown(values)}")
        names = {b.name: b for b, _ in self.blocks}
        out: dict[str, Any] = {}
        for name, v in values.items():
            if name not in names:
                raise ParameterError(f"values: unknown parameter {name!r}; this system's uncertain blocks are "
                                     f"{sorted(names)}")
            b = names[name]
            if isinstance(b, UReal):
                out[name] = b.delta(_real(name, v, "values"))
            else:
                out[name] = np.asarray(v, dtype=complex) / b.bound
        return out

    def at(self, values: Mapping[str, Any] | None = None) -> control.StateSpace:
        """The member at physical parameter values (by exact LFT closure, :meth:`closed`).

        Parameters
        ----------
        values : mapping of str to float (or array)
            Physical values of real parameters (any real number away from the pole of its normalisation,
            also outside its range), and ``rows x cols`` matrices for complex blocks. Blocks not named stay
            at their nominal.

        Raises
        ------
        ParameterError
            An unknown name, a non-finite value, or a member that is not well posed.
        """
        Delta = self.delta_matrix(self.normalised(values or {}))
        A, B, C, D = self.closed(Delta)
        if np.iscomplexobj(A):
            return control.ss(A, B, C, D)
        return self._ss(A, B, C, D)

    def at_normalised(self, deltas: Mapping[str, Any]) -> control.StateSpace:
        """The member at normalised values (a float per real parameter, an array per complex block)."""
        A, B, C, D = self.closed(self.delta_matrix(deltas))
        return control.ss(A, B, C, D) if np.iscomplexobj(A) else self._ss(A, B, C, D)

    def physical(self, deltas: Mapping[str, float]) -> dict[str, float]:
        """The physical values of normalised real deltas."""
        params = self.parameters
        return {k: params[k].value(float(v)) for k, v in deltas.items() if k in params}

    def named(self, inputs: Sequence[str] | str | None = None,
              outputs: Sequence[str] | str | None = None) -> "UncertainSystem":
        """The same system with new signal names (python-control's ``update_names``, returning a copy: the
        system is frozen); a single string names a 1-signal side."""
        def names(new, old, what):
            if new is None:
                return old
            new = (new,) if isinstance(new, str) else tuple(str(x) for x in new)
            if len(new) != len(old):
                raise ParameterError(f"named: {what} must be {len(old)} names; got {shown(new)}")
            return new
        return UncertainSystem(self.M, self.blocks, names(inputs, self.input_labels, "inputs"),
                               names(outputs, self.output_labels, "outputs"))

    # ----------------------------------------------------------------- algebra
    def __add__(self, other: Any) -> "UncertainSystem":
        return _parallel(self, _as_uss(other, like=self, op="add"), 1.0)

    def __radd__(self, other: Any) -> "UncertainSystem":
        return _parallel(_as_uss(other, like=self, op="add"), self, 1.0)

    def __sub__(self, other: Any) -> "UncertainSystem":
        return _parallel(self, _as_uss(other, like=self, op="add"), -1.0)

    def __rsub__(self, other: Any) -> "UncertainSystem":
        return _parallel(_as_uss(other, like=self, op="add"), self, -1.0)

    def __neg__(self) -> "UncertainSystem":
        return _gain_out(self, -1.0)

    def __mul__(self, other: Any) -> "UncertainSystem":
        """``self * other``: ``other`` first, then ``self`` (python-control's order)."""
        return _series(self, _as_uss(other, like=self, op="mul_right"))

    def __rmul__(self, other: Any) -> "UncertainSystem":
        """``other * self``: ``self`` first, then ``other``."""
        return _series(_as_uss(other, like=self, op="mul_left"), self)


# --------------------------------------------------------------------- constructors
def ureal(name: str, nominal: float, lo: float, hi: float) -> UncertainSystem:
    """The 1 x 1 static uncertain system equal to the real parameter (MATLAB's ``ureal`` with a range).

    ``F_u([[-b, 1], [a, p0]], delta) = p0 + a delta / (1 + b delta)`` (module docstring).
    """
    p = UReal(name, nominal, lo, hi)
    D = np.array([[-p.skew, 1.0], [p.gain, p.nominal]])
    return UncertainSystem(control.ss([], [], [], D), ((p, 1),), ("u[0]",), ("y[0]",))


def ultidyn(name: str, shape: tuple[int, int] = (1, 1), bound: float = 1.0) -> UncertainSystem:
    """A static complex full block ``y = Delta u`` (``shape = (rows, cols)``, ``||Delta||_2 <= bound``).

    Frequency-independent: every complex ``Delta`` of norm <= bound is a member, which contains every
    stable LTI ``Delta(s)`` of H-infinity norm <= bound for the stability question (the mu test is
    frequency by frequency). Stored normalised, ``M = [[0, I], [bound I, 0]]``.
    """
    rows, cols = shape
    blk = ComplexBlock(name, rows, cols, bound)
    D = np.block([[np.zeros((cols, rows)), np.eye(cols)], [blk.bound * np.eye(rows), np.zeros((rows, cols))]])
    return UncertainSystem(control.ss([], [], [], D), ((blk, 1),), tuple(f"u[{i}]" for i in range(cols)),
                           tuple(f"y[{i}]" for i in range(rows)))


def _from_parts(p: _Parts, blocks, inputs, outputs) -> UncertainSystem:
    n = p.A.shape[0]
    nw, nu, nz, ny = p.Bw.shape[1], p.Bu.shape[1], p.Cz.shape[0], p.Cy.shape[0]
    B = np.zeros((n, nw + nu))
    B[:, :nw], B[:, nw:] = p.Bw, p.Bu
    C = np.zeros((nz + ny, n))
    C[:nz], C[nz:] = p.Cz, p.Cy
    D = np.zeros((nz + ny, nw + nu))
    D[:nz, :nw], D[:nz, nw:], D[nz:, :nw], D[nz:, nw:] = p.Dzw, p.Dzu, p.Dyw, p.Dyu
    M = control.ss(p.A.reshape(n, n), B, C, D)
    return UncertainSystem(M, tuple(blocks), tuple(inputs), tuple(outputs))


def _as_uss(other: Any, like: UncertainSystem, op: str) -> UncertainSystem:
    """An operand as an UncertainSystem: itself, a StateSpace/TransferFunction (no blocks), or a scalar
    (``k`` times a matrix of ones for addition, as python-control broadcasts; ``k I`` for a product)."""
    if isinstance(other, UncertainSystem):
        return other
    if isinstance(other, control.TransferFunction):
        other = control.ss(other)
    if isinstance(other, control.StateSpace):
        if not control.isctime(other):
            raise ParameterError(f"an uncertain system combines with continuous-time systems only; got dt={other.dt!r}")
        n = other.nstates
        m, q = other.ninputs, other.noutputs
        p = _Parts(np.asarray(other.A, float).reshape(n, n), np.zeros((n, 0)), np.asarray(other.B, float).reshape(n, m),
                   np.zeros((0, n)), np.asarray(other.C, float).reshape(q, n), np.zeros((0, 0)), np.zeros((0, m)),
                   np.zeros((q, 0)), np.asarray(other.D, float).reshape(q, m))
        return _from_parts(p, (), other.input_labels, other.output_labels)
    if _is_number(other) and like is not None:
        k = float(other)
        if not math.isfinite(k):
            raise ParameterError(f"a scalar combined with an uncertain system must be finite; got {k}")
        if op == "add":
            D = k * np.ones((like.noutputs, like.ninputs))
            ins, outs = like.input_labels, like.output_labels
        elif op == "mul_right":  # like * k: k acts on like's inputs
            D = k * np.eye(like.ninputs)
            ins = outs = like.input_labels
        else:  # k * like: k acts on like's outputs
            D = k * np.eye(like.noutputs)
            ins = outs = like.output_labels
        return _as_uss(control.ss([], [], [], D, inputs=list(ins), outputs=list(outs)), like, op)
    raise SimulationTypeError(f"cannot combine an UncertainSystem with {type(other).__name__} ({shown(other)}); "
                              "expected an UncertainSystem, a control.StateSpace or TransferFunction, or a number")


def _append(systems: Sequence[UncertainSystem]) -> tuple[_Parts, list]:
    """The systems side by side (states, inputs and outputs stacked), with the channels of each named block
    gathered: one UReal in several systems becomes one block with the sum of its repeat counts."""
    from scipy.linalg import block_diag

    def bd(mats):
        return block_diag(*mats) if mats else np.zeros((0, 0))

    ps = [s.parts for s in systems]
    A = bd([p.A for p in ps])
    Bw, Bu = bd([p.Bw for p in ps]), bd([p.Bu for p in ps])
    Cz, Cy = bd([p.Cz for p in ps]), bd([p.Cy for p in ps])
    Dzw, Dzu, Dyw, Dyu = (bd([getattr(p, k) for p in ps]) for k in ("Dzw", "Dzu", "Dyw", "Dyu"))
    n = A.shape[0]
    nwt = sum(p.Bw.shape[1] for p in ps)
    nzt = sum(p.Cz.shape[0] for p in ps)
    nut = sum(p.Bu.shape[1] for p in ps)
    nyt = sum(p.Cy.shape[0] for p in ps)
    # scipy's block_diag of 0-size blocks keeps the other dimension; the reshapes make every shape explicit
    Bw, Bu, Cz, Cy = Bw.reshape(n, nwt), Bu.reshape(n, nut), Cz.reshape(nzt, n), Cy.reshape(nyt, n)
    Dzw, Dzu, Dyw, Dyu = Dzw.reshape(nzt, nwt), Dzu.reshape(nzt, nut), Dyw.reshape(nyt, nwt), Dyu.reshape(nyt, nut)
    # gather channels by block name
    order: list[str] = []
    found: dict[str, Block] = {}
    w_idx: dict[str, list[int]] = {}
    z_idx: dict[str, list[int]] = {}
    counts: dict[str, int] = {}
    wo = zo = 0
    for s in systems:
        for b, r in s.blocks:
            cw, cz = _channels(b, r)
            if b.name in found:
                if isinstance(b, ComplexBlock) or isinstance(found[b.name], ComplexBlock):
                    raise ParameterError(f"complex block {b.name!r} appears in two of the systems combined; a complex "
                                         "block may appear once (a repeated full block is not a supported structure): "
                                         "give each its own name")
                if found[b.name] != b:
                    raise ParameterError(f"two different real parameters are named {b.name!r}: {found[b.name]} and {b}; "
                                         "one name is one parameter")
            else:
                found[b.name] = b
                order.append(b.name)
                w_idx[b.name], z_idx[b.name], counts[b.name] = [], [], 0
            w_idx[b.name].extend(range(wo, wo + cw))
            z_idx[b.name].extend(range(zo, zo + cz))
            counts[b.name] += r
            wo += cw
            zo += cz
    pw = [i for nm in order for i in w_idx[nm]]
    pz = [i for nm in order for i in z_idx[nm]]
    parts = _Parts(A, Bw[:, pw], Bu, Cz[pz], Cy, Dzw[np.ix_(pz, pw)], Dzu[pz], Dyw[:, pw], Dyu)
    return parts, [(found[nm], counts[nm]) for nm in order]


def _close(p: _Parts, Q: np.ndarray, R: np.ndarray, S: np.ndarray, T: np.ndarray) -> _Parts:
    """Connect the inputs ``u = Q y + R v`` and read ``e = S y + T v`` (``v`` the new inputs, ``e`` the new
    outputs): with ``F = (I - Q Dyu)^-1``, ``u = F (Q Cy x + Q Dyw w + R v)`` substituted into the
    realisation, exactly. Raises :class:`ParameterError` when ``I - Q Dyu`` is singular (an algebraic loop
    that is not well posed)."""
    nu = p.Bu.shape[1]
    F = _inverse(np.eye(nu) - Q @ p.Dyu, "the interconnection is not well posed: I - Q D has no inverse (an "
                 "algebraic loop of gain 1 through the feedthrough terms)")
    FQ = F @ Q
    FR = F @ R
    H = np.eye(p.Cy.shape[0]) + p.Dyu @ FQ
    return _Parts(
        A=p.A + p.Bu @ FQ @ p.Cy,
        Bw=p.Bw + p.Bu @ FQ @ p.Dyw,
        Bu=p.Bu @ FR,
        Cz=p.Cz + p.Dzu @ FQ @ p.Cy,
        Cy=S @ H @ p.Cy,
        Dzw=p.Dzw + p.Dzu @ FQ @ p.Dyw,
        Dzu=p.Dzu @ FR,
        Dyw=S @ H @ p.Dyw,
        Dyu=S @ p.Dyu @ FR + T,
    )


def _is_number(x: Any) -> bool:
    return isinstance(x, (int, float, np.integer, np.floating)) and not isinstance(x, bool)


def _dims(a: UncertainSystem, b: UncertainSystem, what: str, need: tuple[int, int], got: tuple[int, int]) -> None:
    if need != got:
        raise ParameterError(f"{what}: dimensions do not match: {need} against {got}")


def _parallel(a: UncertainSystem, b: UncertainSystem, sign: float) -> UncertainSystem:
    _dims(a, b, "a + b", (a.noutputs, a.ninputs), (b.noutputs, b.ninputs))
    parts, blocks = _append([a, b])
    m, q = a.ninputs, a.noutputs
    Q = np.zeros((2 * m, 2 * q))
    R = np.vstack([np.eye(m), np.eye(m)])
    S = np.hstack([np.eye(q), sign * np.eye(q)])
    return _from_parts(_close(parts, Q, R, S, np.zeros((q, m))), blocks, a.input_labels, a.output_labels)


def _series(a: UncertainSystem, b: UncertainSystem) -> UncertainSystem:
    """``a * b``: ``b`` first, then ``a``."""
    _dims(a, b, "a * b (inputs of a, outputs of b)", (a.ninputs,), (b.noutputs,))
    parts, blocks = _append([a, b])
    ma, qa, mb, qb = a.ninputs, a.noutputs, b.ninputs, b.noutputs
    Q = np.zeros((ma + mb, qa + qb))
    Q[:ma, qa:] = np.eye(ma)  # u_a = y_b
    R = np.vstack([np.zeros((ma, mb)), np.eye(mb)])  # u_b = v
    S = np.hstack([np.eye(qa), np.zeros((qa, qb))])
    return _from_parts(_close(parts, Q, R, S, np.zeros((qa, mb))), blocks, b.input_labels, a.output_labels)


def _gain_out(a: UncertainSystem, k: float) -> UncertainSystem:
    p = a.parts
    return _from_parts(_Parts(p.A, p.Bw, p.Bu, p.Cz, k * p.Cy, p.Dzw, p.Dzu, k * p.Dyw, k * p.Dyu), a.blocks,
                       a.input_labels, a.output_labels)


def feedback(sys1: Any, sys2: Any = 1, sign: int = -1) -> UncertainSystem:
    """``sys1`` with ``sys2`` in its feedback path (python-control's :func:`control.feedback`): ``u1 = v +
    sign * y2``, ``u2 = y1``, output ``y1``. Either may be uncertain, a StateSpace, a TransferFunction or a
    number (``k I``)."""
    if sign not in (-1, 1):
        raise ParameterError(f"feedback: sign must be -1 or +1; got {shown(sign)}")
    if _is_number(sys1):
        s2 = _as_uss(sys2, like=None, op="")  # type: ignore[arg-type]
        s1 = _as_uss(control.ss([], [], [], float(sys1) * np.eye(s2.ninputs, s2.noutputs)), like=s2, op="")
    else:
        s1 = _as_uss(sys1, like=None, op="")  # type: ignore[arg-type]
        s2 = _as_uss(sys2, like=s1, op="mul_right")
    if (s2.ninputs, s2.noutputs) != (s1.noutputs, s1.ninputs):
        raise ParameterError(f"feedback: sys2 must be {s1.ninputs} x {s1.noutputs} (outputs x inputs of sys1 "
                             f"reversed); got {s2.noutputs} x {s2.ninputs}")
    parts, blocks = _append([s1, s2])
    m1, q1, m2, q2 = s1.ninputs, s1.noutputs, s2.ninputs, s2.noutputs
    Q = np.zeros((m1 + m2, q1 + q2))
    Q[:m1, q1:] = sign * np.eye(m1)
    Q[m1:, :q1] = np.eye(m2)
    R = np.vstack([np.eye(m1), np.zeros((m2, m1))])
    S = np.hstack([np.eye(q1), np.zeros((q1, q2))])
    return _from_parts(_close(parts, Q, R, S, np.zeros((q1, m1))), blocks, s1.input_labels, s1.output_labels)


def uinterconnect(systems: Sequence[Any], inplist: Sequence[str], outlist: Sequence[str]) -> UncertainSystem:
    """Connect systems by signal name (the implicit-connection idiom of :func:`control.interconnect`).

    Every input of a subsystem named in ``inplist`` is driven by that external input; every other input is
    driven by the subsystem output of the same name (signs by :func:`control.summing_junction`, which
    labels its inputs). The outputs are the subsystem outputs named in ``outlist``.

    Raises
    ------
    ParameterError
        An output name used by two subsystems, an input that is neither external nor connected, a name in
        ``inplist``/``outlist`` that no subsystem has, or an interconnection that is not well posed.
    """
    syss = [s if isinstance(s, UncertainSystem) else _as_uss(s, like=None, op="") for s in systems]  # type: ignore[arg-type]
    inplist, outlist = [str(x) for x in inplist], [str(x) for x in outlist]
    in_names = [nm for s in syss for nm in s.input_labels]
    out_names = [nm for s in syss for nm in s.output_labels]
    dup = sorted({nm for nm in out_names if out_names.count(nm) > 1})
    if dup:
        raise ParameterError(f"uinterconnect: output signal {dup[0]!r} is produced by more than one system; "
                             "signal names must be unique (rename with the systems' outputs=...)")
    for nm in inplist:
        if nm not in in_names:
            raise ParameterError(f"uinterconnect: inplist names {nm!r}, which is no subsystem's input; inputs are "
                                 f"{sorted(set(in_names))}")
    for nm in outlist:
        if nm not in out_names:
            raise ParameterError(f"uinterconnect: outlist names {nm!r}, which is no subsystem's output; outputs are "
                                 f"{sorted(out_names)}")
    parts, blocks = _append(syss)
    Q = np.zeros((len(in_names), len(out_names)))
    R = np.zeros((len(in_names), len(inplist)))
    for i, nm in enumerate(in_names):
        if nm in inplist:
            R[i, inplist.index(nm)] = 1.0
        elif nm in out_names:
            Q[i, out_names.index(nm)] = 1.0
        else:
            raise ParameterError(f"uinterconnect: input {nm!r} is neither in inplist nor any system's output "
                                 "(unconnected)")
    S = np.zeros((len(outlist), len(out_names)))
    for k, nm in enumerate(outlist):
        S[k, out_names.index(nm)] = 1.0
    return _from_parts(_close(parts, Q, R, S, np.zeros((len(outlist), len(inplist)))), blocks, inplist, outlist)


def from_parametric(nominal: Any, terms: Mapping[str, tuple], params: Mapping[str, UReal],
                    remainder: Mapping[str, np.ndarray] | None = None, *, rank_rtol: float = 1e-12,
                    remainder_name: str = "remainder") -> UncertainSystem:
    """The family ``A(p) = A0 + sum_i (p_i - p0_i) A_i`` (likewise B, C, D) as an LFT, plus an enclosed remainder.

    Each term ``[[A_i, B_i], [C_i, D_i]]`` is factored at its numerical rank ``r_i`` by the SVD,
    ``U S V^T = L_i R_i`` (``L_i = U sqrt(S)``, ``R_i = sqrt(S) V^T``, singular values below ``rank_rtol``
    times the largest dropped), so that ``(p_i - p0_i) L_i R_i = L_i [(p_i - p0_i) I_{r_i}] R_i``: the
    parameter appears as a real scalar repeated ``r_i`` times, through its normalisation (module docstring).
    Dropping singular values is exact up to their size; they are below ``rank_rtol`` relative, and the
    size dropped is part of what the caller's remainder must cover if it matters.

    The remainder: an entrywise bound ``R_X >= 0`` (``X`` in ``"A", "B", "C", "D"``) on the deviation ``E``
    of the true family from the affine part over the whole box. The stacked deviation ``E = [[E_A, E_B],
    [E_C, E_D]]`` satisfies ``|E| <= R`` entrywise, hence ``||E||_2 <= || |E| ||_2 <= ||R||_2`` (the
    spectral norm is monotone in the entrywise absolute value, Horn and Johnson, Matrix Analysis, 8.1.18),
    so ``E`` is one member of the complex full block ``Delta_R`` of bound ``||R||_2`` (square, of the size of
    ``[[A, B], [C, D]]``) entering as ``[x'; y] += E [x; u]``: a sound (conservative) enclosure.

    Parameters
    ----------
    nominal : control.StateSpace
        ``(A0, B0, C0, D0)`` at the nominal of every parameter.
    terms : mapping of name to (A_i, B_i, C_i, D_i)
        The derivative of the family along each PHYSICAL parameter (any of the four may be 0 / None).
    params : mapping of name to UReal
        One per term, same names.
    remainder : mapping of "A"/"B"/"C"/"D" to arrays, optional
        Entrywise bounds (>= 0, finite) on the non-affine deviation over the box.

    Raises
    ------
    ParameterError
        A name in ``terms`` without a parameter (or the reverse), a term of the wrong shape, a negative or
        non-finite remainder bound, or a result past :data:`LFT_MAX_CHANNELS` / :data:`LFT_MAX_STATES`.
    """
    if isinstance(nominal, control.TransferFunction):
        nominal = control.ss(nominal)
    if not isinstance(nominal, control.StateSpace):
        raise SimulationTypeError(f"from_parametric: nominal must be a control.StateSpace; got {type(nominal).__name__}")
    A0, B0, C0, D0 = (np.atleast_2d(np.asarray(x, dtype=float)) for x in (nominal.A, nominal.B, nominal.C, nominal.D))
    n, m, q = nominal.nstates, nominal.ninputs, nominal.noutputs
    A0, B0, C0, D0 = A0.reshape(n, n), B0.reshape(n, m), C0.reshape(q, n), D0.reshape(q, m)
    extra_t = sorted(set(terms) - set(params))
    extra_p = sorted(set(params) - set(terms))
    if extra_t:
        raise ParameterError(f"from_parametric: term {extra_t[0]!r} has no parameter in params; params are "
                             f"{sorted(params)}")
    if extra_p:
        raise ParameterError(f"from_parametric: parameter {extra_p[0]!r} has no term in terms; terms are {sorted(terms)}")
    if n > LFT_MAX_STATES:
        raise ParameterError(f"from_parametric: {n} states; the documented limit is LFT_MAX_STATES = {LFT_MAX_STATES}")
    shapes = {"A": (n, n), "B": (n, m), "C": (q, n), "D": (q, m)}
    Ws, Bs, Cs_, Ds_ = [], [], [], []  # per block: columns into [x'; y], rows from [x; u]
    blocks = []
    total = 0
    for name, term in terms.items():
        p = params[name]
        if not isinstance(p, UReal) or p.name != name:
            raise ParameterError(f"from_parametric: params[{name!r}] must be a UReal named {name!r}; got {shown(p)}")
        if not isinstance(term, (tuple, list)) or len(term) != 4:
            raise ParameterError(f"from_parametric: terms[{name!r}] must be (A_i, B_i, C_i, D_i); got {shown(term)}")
        mats = []
        for key, X in zip("ABCD", term):
            X = np.zeros(shapes[key]) if X is None else np.asarray(X, dtype=float)
            if X.ndim == 0 and X == 0:
                X = np.zeros(shapes[key])
            if X.shape != shapes[key] or not np.all(np.isfinite(X)):
                raise ParameterError(f"from_parametric: terms[{name!r}] {key}_i must be a finite {shapes[key]} array; "
                                     f"got shape {X.shape}")
            mats.append(X)
        T = np.block([[mats[0], mats[1]], [mats[2], mats[3]]])
        U, s, Vt = np.linalg.svd(T)
        r = int(np.sum(s > rank_rtol * s[0])) if s.size and s[0] > 0 else 0
        if r == 0:
            continue
        total += r
        if total > LFT_MAX_CHANNELS:
            raise ParameterError(f"from_parametric: {total} uncertainty channels so far (parameter {name!r} adds "
                                 f"rank {r}); the documented limit is LFT_MAX_CHANNELS = {LFT_MAX_CHANNELS}")
        sq = np.sqrt(s[:r])
        L, Rr = U[:, :r] * sq, sq[:, None] * Vt[:r]
        # (p - p0) = F_u([[-b, 1], [a, 0]], delta): w = delta z, z = -b w + Rr [x; u], contribution a w
        Ws.append((p, r, L * p.gain, Rr))
        blocks.append((p, r))
    comp = None
    if remainder:
        unknown = sorted(set(remainder) - set("ABCD"))
        if unknown:
            raise ParameterError(f"from_parametric: remainder key {unknown[0]!r}; expected some of 'A', 'B', 'C', 'D'")
        Rm = np.zeros((n + q, n + m))
        for key, X in remainder.items():
            X = np.asarray(X, dtype=float)
            if X.shape != shapes[key] or not np.all(np.isfinite(X)) or np.any(X < 0):
                raise ParameterError(f"from_parametric: remainder[{key!r}] must be a finite {shapes[key]} array of "
                                     f"entrywise bounds >= 0; got {shown(X)}")
            r0, c0 = (0 if key in "AB" else n), (0 if key in "AC" else n)
            Rm[r0:r0 + X.shape[0], c0:c0 + X.shape[1]] = X
        bound = float(np.linalg.norm(Rm, 2))
        if bound > 0:
            # ||R||_2 computed in floating point; enlarge by a relative 1e-12 to cover its rounding
            bound *= 1.0 + 1e-12
            total += n + q
            if total > LFT_MAX_CHANNELS:
                raise ParameterError(f"from_parametric: {total} uncertainty channels with the remainder's {n + q}; "
                                     f"the documented limit is LFT_MAX_CHANNELS = {LFT_MAX_CHANNELS}")
            comp = ComplexBlock(remainder_name, n + q, n + m, bound)
            blocks.append((comp, 1))
    # assemble M
    nw = sum(r for _, r, _, _ in Ws) + (n + q if comp else 0)
    nz = sum(r for _, r, _, _ in Ws) + (n + m if comp else 0)
    Lw = np.zeros((n + q, nw))
    Rz = np.zeros((nz, n + m))
    Dzw = np.zeros((nz, nw))
    i = 0
    for p, r, L, Rr in Ws:
        Lw[:, i:i + r] = L
        Rz[i:i + r] = Rr
        Dzw[i:i + r, i:i + r] = -p.skew * np.eye(r)
        i += r
    if comp:
        Lw[:, i:] = comp.bound * np.eye(n + q)
        Rz[i:] = np.eye(n + m)
    parts = _Parts(A0, Lw[:n], B0, Rz[:, :n], C0, Dzw, Rz[:, n:], Lw[n:], D0)
    return _from_parts(parts, blocks, nominal.input_labels, nominal.output_labels)

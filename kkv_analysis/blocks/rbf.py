"""Gaussian radial-basis-function layer of (17)-(18).

The paper does not give the centres or widths. Our choice (a named,
documented parameter): ``n_nodes`` centres on the diagonal of the input
space, ``mu_i = c_i [1, ..., 1]`` with ``c_i`` equally spaced on
``[center_min, center_max]``, all with the same width ``width``. The input is
``z = [xi, omega, r]`` (7 entries), as in (45) and (56).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ..limits import MAX_RBF_NODES
from ..parameters import Validated, param
from .kernel import kernel
from .layout import Field, Layout

__all__ = ["RBFParams", "rbf_layer", "rbf_node", "RBF_INPUT_LAYOUT"]

#: the network's input z = [xi, omega, r] of (45), (56)
RBF_INPUT_LAYOUT = Layout.of(
    Field("xi", (3,), "rad", "attitude"), Field("omega", (3,), "rad/s", "body rates"),
    Field("r", (), "", "dynamic signal r (36)"),
)
INPUT_SIZE = RBF_INPUT_LAYOUT.size


@dataclass(frozen=True)
class RBFParams(Validated):
    """Centres and widths of the RBF network (18); our reconstruction."""

    section = "controller.rbf"
    n_nodes: int = param(
        7, domain="int", lo=1, hi=MAX_RBF_NODES, doc=f"number of Gaussian nodes m (17); at most {MAX_RBF_NODES}"
    )
    center_min: float = param(-1.0, doc="first centre coordinate c_1 (18)")
    center_max: float = param(1.0, doc="last centre coordinate c_m (18)")
    width: float = param(1.5, domain="positive", doc="Gaussian width σ_i (18)")

    def _check(self) -> None:
        if self.center_max < self.center_min:
            self._fail("center_max", f"must be >= center_min = {self.center_min:g}; got {self.center_max:g}")

    @cached_property
    def centers(self) -> np.ndarray:
        """Centre matrix mu, shape (n_nodes, 7)."""
        c = np.linspace(self.center_min, self.center_max, self.n_nodes)
        return np.repeat(c[:, None], INPUT_SIZE, axis=1)


@kernel
def rbf_node(z: np.ndarray, i_z: int, centers: np.ndarray, k: int, width: float) -> float:
    """Phi_k(z) of (18), ``exp(-|z - mu_k|^2 / sigma^2)``, for ``z = z[i_z:i_z + 7]`` and centre row ``k``: the
    one place (18) is written (:func:`rbf_layer` and the compiled law call it; the squared distance is summed
    from 0.0 in column order; ``centers`` has :data:`INPUT_SIZE` columns)."""
    acc = 0.0
    for j in range(INPUT_SIZE):  # a compile-time constant: the compiled loop is unrolled
        d = z[i_z + j] - centers[k, j]
        acc += d * d
    return np.exp(-acc / (width * width))


@kernel
def rbf_layer(z: np.ndarray, centers: np.ndarray, width: float) -> np.ndarray:
    """Phi(z) of (18) for each centre row (:func:`rbf_node`; a kernel, see ``kinematics``)."""
    out = np.empty(centers.shape[0])
    for k in range(centers.shape[0]):
        out[k] = rbf_node(z, 0, centers, k, width)
    return out

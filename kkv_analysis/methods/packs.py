"""What the packs of every method's compiled kernels share: the shared field names and the value conversion.

numba cannot take the frozen parameter dataclasses, so the engine passes its
kernels one named tuple of parameter values, scalars and layout offsets, a
*pack*: the fields every method's pack holds (:data:`SHARED_FIELDS`, the
plant, actuator and reference values, and :data:`LAYOUT_FIELDS`, the block
offsets in the closed-loop state and the record's checks), filled by
:func:`kkv_analysis.engine.packing.shared_fields`, then the method's own,
filled by its record's ``pack``. Each method declares its pack class in its
package (a module-level named tuple, so numba's on-disk cache can name it).

Every fixed-size vector or matrix (inertias, gains, Delta G, the plant's
coefficients, the reference's values) is a tuple of floats
(:func:`float_tuple`; nested row by row for a matrix, indexed ``dG[i][j]``):
numba passes a tuple by value, so reading it costs no atomic reference count
in the right-hand side (an array field costs an increment and a decrement per
evaluation, since its live range spans the kernels' branches and loops, where
numba's reference count pruning cannot reach it). Only arrays whose length is
not fixed by the loop's structure (the RBF centres, m rows) stay arrays
(:func:`float_array`), and the input delay's history (``hist_t``, ``hist_y``,
``hist_n``: arrays the integrator appends to, read only when ``in_delay > 0``,
so a run without a delay never touches them). The kernels read a pack by field name, so its field
order matters to no formula.
"""

from __future__ import annotations

import numpy as np

__all__ = ["SHARED_FIELDS", "LAYOUT_FIELDS", "float_tuple", "float_array"]

#: plant (plant_rhs), actuator map (shared by plant, observer and controller, as in ClosedLoop.params_for), reference
SHARED_FIELDS = (
    "J", "J_true", "dG", "A_h", "B_h", "d_bias", "d_amp", "d_phase", "plant_coeffs", "act_code", "act_a", "act_b",
    "offset", "amplitude", "period", "band", "prefiltered", "wn", "zeta",
    # the transport delay on the control input [s] (0: none) and the history u(t - tau) is read from
    # (kkv_analysis.blocks.input_delay; placeholders of one entry without a delay, which no kernel reads)
    "in_delay", "hist_t", "hist_y", "hist_n",
    # the control torque's saturation per axis [N m] (0: none) and whether any axis has one
    "torque_limit", "torque_limited",
    # the sampled controller's period [s] (0: continuous; kkv_analysis.blocks.hardware)
    "sample_period",
)
#: the blocks' bounds in the closed-loop state, the bounds of the controller's u, and the record's checks
LAYOUT_FIELDS = (
    "plant_lo", "plant_hi", "obs_lo", "obs_hi", "ctrl_lo", "ctrl_hi", "ref_lo", "ref_hi", "u_lo", "u_hi",
    "band_stop",
)


def float_array(a) -> np.ndarray:
    """``a`` as a C-contiguous float64 array."""
    return np.ascontiguousarray(np.asarray(a, dtype=np.float64))


def float_tuple(a) -> tuple:
    """The float64 values of a 1-D or 2-D array as a tuple of floats (of rows, for a matrix)."""
    a = np.asarray(a, dtype=np.float64)
    if a.ndim == 1:
        return tuple(a.tolist())
    if a.ndim == 2:
        return tuple(map(tuple, a.tolist()))
    raise ValueError(f"float_tuple: a must be 1-D or 2-D; got shape {a.shape}")

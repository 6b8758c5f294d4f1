"""kkv-analysis: executable, audited evidence for Ning et al. (2023).

The package models the attitude loop of a kinetic kill vehicle (KKV) with a
non-affine control torque, an output constraint handled by a tanh mapping, a
super-twisting disturbance observer, an RBF neural network with
sigma-modification and a backstepping controller whose control is the integral
of an indirect signal, as python-control ``NonlinearIOSystem`` blocks.
"""

from importlib.metadata import PackageNotFoundError, version as _version

try:
    __version__ = _version("kkv-analysis")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0.0.0+unknown"

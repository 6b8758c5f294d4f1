"""Trim, linearisation, loop breaking and stability margins of the closed loop.

* :mod:`.trim`: operating points of the closed loop (time-varying terms frozen by
  :func:`~.trim.trim_scenario`) and of the plant, with residual checks and a
  simulate-and-refine fallback; linearisation, extrapolated in sqrt(step) so the
  observer's |e|^(1/2) term gets its exact derivative.
* :mod:`.loops`: the plant P and the controller side K linearised at a trim;
  L_i = -K P and L_o = -P K (negative-feedback convention), and the check that
  the closed-loop eigenvalues equal the poles rebuilt from each broken loop.
* :mod:`.margins`: the public face of the margin functions (and their definitions):
  classical (gain, phase and delay over all crossovers), uniform-gain and disk margins,
  loop-at-a-time, multi-loop, uniform and input-output, per frequency, on continuous or
  discrete LTI loops, checked against published examples (tests/test_margins_references.py).
  They live in :mod:`.lti` (time base, frequency response, grids, stable / marginal /
  unstable), :mod:`.classical`, :mod:`.disk` and :mod:`.margin_results` (the result
  dataclasses); :mod:`.mu`: the bounds on mu the multi-loop disk margins need (and mu for
  full and repeated scalar blocks).
* :mod:`.gang_of_four`: S, T, PS and KS at plant input and output with their H-infinity
  norms and peak frequencies, computed as norms (:mod:`.hinf`, SLICOT AB13DD); :mod:`.nu_gap`:
  the Vinnicombe nu-gap between two plants.
* :mod:`.operating_point`: the whole margin set at one trim, as the margins
  study and the Monte Carlo study use it; :mod:`.criteria`: the thresholds
  each reduced margin is tested against, and the pass/fail rule both use.
* :mod:`.uncertain`: uncertain systems as LFTs (``ureal``, complex blocks, ``+``, ``*``,
  ``feedback``, ``uinterconnect``, ``from_parametric``), the members by exact LFT closure;
  :mod:`.robust`: robust stability over the box with a proven lower bound and a verified
  destabilising member (the proof's LMIs in :mod:`.robust_lmi`, its exact checks in
  :mod:`.exact`); :mod:`.robust_disk`: the worst-case disk margin.
* :mod:`.describing`: describing functions of the super-twisting observer, for
  margins at a finite observer error amplitude.
* :mod:`.frequency_estimate`: the nonlinear loop's loop-at-a-time responses estimated
  from simulated sine runs at the plant input and the measured attitude (MATLAB's
  ``frestimate``), against the linearisation's.
"""

from .robust import RobustStability, robust_stability
from .robust_disk import WorstCaseDiskMargin, worst_case_disk_margin
from .uncertain import ComplexBlock, UncertainSystem, UReal, feedback, from_parametric, uinterconnect, ultidyn, ureal

__all__ = ["ComplexBlock", "RobustStability", "UncertainSystem", "UReal", "WorstCaseDiskMargin", "feedback",
           "from_parametric", "robust_stability", "uinterconnect", "ultidyn", "ureal", "worst_case_disk_margin"]

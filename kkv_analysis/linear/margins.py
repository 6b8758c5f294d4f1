"""Stability margins of LTI loop transfers: classical, delay, disk, multi-loop.

Conventions
-----------
A *loop transfer* ``L`` is a square (m x m) :class:`control.StateSpace` (or
:class:`control.TransferFunction`), continuous-time or discrete-time with a
sampling period ``dt > 0``, in **negative** feedback with the identity, i.e.
the closed loop is ``feedback(L, I)``; ``S = (I + L)^-1`` and
``T = L (I + L)^-1 = I - S``. Breaking the loop at the plant input gives
``L_i = K P``, at the plant output ``L_o = P K``. Frequencies are in rad/s
in both time domains: a discrete loop is evaluated at ``z = exp(j w dt)``
for ``0 <= w <= pi / dt`` (the Nyquist frequency plays the part of
``w = inf``).

Nominal stability comes first (:func:`stability`): *stable*, *marginal*
(a closed-loop pole within ``STABILITY_RTOL * max(1, ||A_cl||)`` of the
imaginary axis, or of the unit circle -- too close to say on which side it
lies) or *unstable*. Margins measure the distance to instability of a loop
that is not unstable: they are computed for stable and marginal loops (with
the status and the tolerance in the result) and are NaN for an unstable one
-- never numbers that look like margins. Every undefined number is NaN,
never None.

Definitions (and where they come from)
--------------------------------------
Classical margins (:func:`classical_margins`), SISO ``L``:

* gain crossovers ``w_g``: ``|L(j w_g)| = 1``; phase crossovers ``w_p``:
  ``L(j w_p)`` real and negative (including ``w = 0`` and ``w = inf`` --
  the Nyquist frequency in discrete time -- when ``L`` is finite, real and
  negative there). At a phase crossover the critical gain
  ``k = -1 / L(j w_p)`` makes ``1 + k L`` vanish on the imaginary axis; the
  stable gain range containing 1 is ``(k_lower, k_upper)`` with
  ``k_upper`` the smallest critical gain above 1 (``inf`` if none) and
  ``k_lower`` the largest below 1 (``0`` if none). The reported gain margin
  is the one nearer to 0 dB. A critical gain beyond ``CRITICAL_GAIN_LIMIT``
  (+-200 dB) is not a margin but round-off: an integrator (a pole at s = 0)
  that the realisation has split into a pair at +-1e-8 j, or a zero at
  s = 0 moved off it, gives a "phase crossover" there with ``|L|`` of 1e14
  or 1e-14; such crossovers are dropped, at ``w = 0`` and at every ``w``.
* phase margin at crossover k: ``PM_k = angle(L(j w_k)) + 180 deg``, wrapped
  to (-180, 180]; the phase margin is the ``PM_k`` of least magnitude.
* delay margin: a delay ``tau`` multiplies ``L`` by ``exp(-j w tau)``; the
  loop first touches -1 when ``w_k tau = PM_k^+`` at some crossover, with
  ``PM_k^+ = PM_k mod 360 deg`` in [0, 360). Hence
  ``DM = min_k PM_k^+ [rad] / w_k [rad/s]`` (seconds), over **all** gain
  crossovers. This holds only when ``|L(j inf)| = |D| < 1``: with
  ``|D| >= 1`` the delayed loop ``L(s) exp(-s tau)`` is of neutral type and,
  for every ``tau > 0``, has closed-loop roots with real part near
  ``ln|D| / tau`` (at ``exp(-s tau) = -1/D``: for ``L = (2s+1)/(s+3)`` and
  ``tau = 0.1`` s, ``6.93 + 220 j``), so ``DM = 0`` and the result says why
  (``delay_margin_note``). A discrete loop has no ``w = inf``: its delay
  margin is the same minimum over the crossovers up to the Nyquist
  frequency, in seconds (``DM / dt`` sampling periods).
  (:func:`control.stability_margins` by default reports one crossover only;
  here the crossovers are found on a dense log grid, refined by
  :func:`scipy.optimize.brentq`, and those of
  ``stability_margins(L, returnall=True)`` are merged in once verified.)

Disk margins (:func:`disk_margin`), Seiler, Packard & Gahinet, "An
introduction to disk margins", IEEE Control Systems Magazine 40(5), 2020:

* the loop gain is multiplied by ``f`` in the disk
  ``D(alpha, sigma) = {(1 + (1 - sigma)/2 delta) / (1 - (1 + sigma)/2 delta) :
  |delta| < alpha}``; ``sigma = 0`` balanced, ``sigma = +1`` S-based,
  ``sigma = -1`` T-based;
* SISO: ``alpha_max = 1 / || S + (sigma - 1)/2 ||_inf``;
* multi-loop (an independent ``f_i`` in every channel at once):
  ``alpha_max = 1 / sup_w mu_Delta(S(jw) + (sigma - 1)/2 I)`` with ``Delta``
  diagonal complex. ``mu`` is bounded above (:mod:`.mu`: the D-scaling
  bound, vectorised over the grid, BFGS where it can raise the sup; for up
  to three channels it is mu itself, the number of SLICOT AB13MD, what
  :func:`control.disk_margins` uses), so ``alpha`` is a **lower bound**; a lower bound on ``mu``
  (``max_Q rho(Q M)`` over unitary diagonal ``Q``) at the worst frequency
  gives an upper bound ``alpha_upper``, and ``exact`` says whether the two
  met (to ``EXACT_RTOL``), whatever the number of channels. A MIMO loop
  asked for without ``loop=`` gets both answers in one call, as MATLAB's
  ``diskmargin`` gives them: the multi-loop margin, with every channel's
  loop-at-a-time margin in ``loop_at_a_time``.
* disk to margins (:func:`disk_gain_phase`): the disk's boundary circle
  meets the real axis at ``g_1 = f(-alpha)`` and ``g_2 = f(+alpha)``.
  While ``|1 + sigma| alpha / 2 < 1`` the disk is the inside of that circle;
  at ``= 1`` a half plane (``g_2 = inf``); beyond, the **outside** of the
  circle, whose second intercept is then negative. The positive gains in the
  disk form the gain interval ``[gmin, gmax]`` (``gmin = 0`` once the gain
  may drop to zero, ``gmax = inf`` when unbounded); the unit circle meets the
  boundary circle where ``cos(PM) = (1 + g_1 g_2) / (g_1 + g_2)`` (the circle
  through ``g_1, g_2`` symmetric about the real axis; ``cos PM = g_1`` for
  the half plane), with the *signed* intercepts -- so ``alpha = 6, sigma = 0``
  gives ``g = -1/2, -2`` and ``PM = arccos(-0.8) = 143.13 deg`` -- and
  ``PM = 180 deg`` when the whole unit circle lies in the disk. The single
  disk gain margin ``gain_margin_db`` is the smaller of ``-dB(gmin)`` and
  ``dB(gmax)`` (for ``sigma = 0`` the two are equal).
* simultaneous input-and-output perturbations (:func:`simultaneous_disk_margin`):
  ``f`` factors at every plant input and every plant output at once; the
  matrix seen by ``diag(delta)`` is derived in that function's docstring.
* as a function of frequency (:func:`disk_margin_curve`): ``alpha(w) =
  1 / mu(M(jw))`` and the gain and phase margins of its disk at each ``w``
  (MATLAB's ``diskmarginplot``).

The worst-case frequency is refined beyond the grid by bounded Brent
minimisation (scipy's ``minimize_scalar(method="bounded")``, in ``log10 w``)
between the grid neighbours of the few largest local maxima of ``mu``, twins
and round-off ties merged so that they cannot crowd out a peak, with a bounded
number of evaluations (:func:`.disk._worst_frequency_steps`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

# The definitions live in small modules (lti: time base, response, grids, stability; classical; disk;
# margin_results); this module is the public face and re-exports them, private helpers included, so
# ``margins.X`` keeps working for the callers and tests that use it.
from .classical import (  # noqa: F401
    _UNIT_RTOL, CRITICAL_GAIN_LIMIT, DC_INTEGRATOR_GAIN, _max_real_scaled, classical_margins, loop_at_a_time,
    loop_at_a_time_margins, uniform_gain_margin,
)
from .disk import (  # noqa: F401
    EXACT_RTOL, _disk_from_M, _sensitivity, _worst_frequency, disk_gain_phase, disk_margin, disk_margin_curve,
    disk_margins_mimo, simultaneous_disk_margin, simultaneous_disk_margins,
)
from .lti import (  # noqa: F401
    DEFINED_STATUSES, STABILITY_RTOL, STABILITY_STATUSES, ParameterError, _as_ss, _check_grid, _check_siso,
    _check_square, _freqresp, _siso_resp, closed_loop_poles, frequency_grid, nominally_stable, stability,
)
from .margin_results import (
    ClassicalMargins, DiskMargin, DiskMarginCurve, LoopResponse, SigmaData, UniformGainMargin,
)

__all__ = [
    "ClassicalMargins",
    "DiskMargin",
    "DiskMarginCurve",
    "UniformGainMargin",
    "SigmaData",
    "LoopResponse",
    "stability",
    "nominally_stable",
    "closed_loop_poles",
    "classical_margins",
    "loop_at_a_time",
    "loop_at_a_time_margins",
    "disk_margin",
    "disk_margin_curve",
    "disk_gain_phase",
    "simultaneous_disk_margin",
    "disk_margins_mimo",
    "simultaneous_disk_margins",
    "sigma_plot_data",
    "loop_response",
    "frequency_grid",
    "uniform_gain_margin",
    "STABILITY_RTOL",
    "STABILITY_STATUSES",
    "DEFINED_STATUSES",
    "CRITICAL_GAIN_LIMIT",
    "EXACT_RTOL",
]


# --------------------------------------------------------------------------
# report data
# --------------------------------------------------------------------------
def sigma_plot_data(L: Any, omega: Any) -> SigmaData:
    """Singular values of ``S = (I + L)^-1`` and ``T = I - S`` over ``omega``.

    Parameters
    ----------
    L : control.StateSpace
        Square loop transfer at one loop point (``K P`` at the plant input,
        ``P K`` at the plant output).
    omega : array_like
        Frequencies [rad/s].

    Returns
    -------
    SigmaData
    """
    L = _as_ss(L)
    m = _check_square(L)
    w = _check_grid(omega)
    S = _sensitivity(L)
    Sj = _freqresp(S, w)
    Tj = np.eye(m)[None, :, :] - Sj
    sS = np.linalg.svd(Sj, compute_uv=False)
    sT = np.linalg.svd(Tj, compute_uv=False)
    iS = int(np.argmax(sS[:, 0]))
    iT = int(np.argmax(sT[:, 0]))
    return SigmaData(
        omega=w, sigma_S=sS, sigma_T=sT,
        peak_S=float(sS[iS, 0]), peak_T=float(sT[iT, 0]),
        peak_S_frequency=float(w[iS]), peak_T_frequency=float(w[iT]),
    )


def loop_response(L: Any, omega: Any) -> LoopResponse:
    """Bode and Nyquist data of a SISO loop (one channel: use
    :func:`loop_at_a_time` first).

    Parameters
    ----------
    L : control.StateSpace
        SISO loop transfer.
    omega : array_like
        Frequencies [rad/s] (> 0).

    Returns
    -------
    LoopResponse
    """
    L = _as_ss(L)
    _check_siso(L)
    w = _check_grid(omega)
    w = w[w > 0]
    H = _siso_resp(L, w)
    with np.errstate(divide="ignore"):
        mag = 20.0 * np.log10(np.abs(H))
    phase = np.degrees(np.unwrap(np.angle(H)))
    return LoopResponse(omega=w, magnitude_db=mag, phase_deg=phase, real=H.real, imag=H.imag)


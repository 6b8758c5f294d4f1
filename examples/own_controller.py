"""Your own controller in the KKV loop: a PD law as a ``control.nlsys``, simulated, and its margins.

The controller block is wired by signal name: it may read ``xi``, ``omega``, ``d_hat``, ``xi_d``,
``xi_d_dot``, ``y_up``, ``y_low`` (each ``[0..2]``) and must output ``u[0..2]``. Here
``u = -K_P (xi - xi_d) - K_D omega`` on each axis. With the linear actuator ``g(u) = u`` the plant at rest
is a double integrator per axis (``xi' = G(0) omega = omega``, ``omega' = u``), so the closed loop's
poles there are the roots of ``s^2 + K_D s + K_P`` = ``(s + 1)(s + 4)``, and the loop broken at the plant
input is ``L = (K_D s + K_P) / s^2`` per axis (phase margin ``atan(K_D w_c / K_P)`` at ``|L(j w_c)| = 1``).

Run: ``python examples/own_controller.py``.
"""

from __future__ import annotations

import control as ct
import numpy as np

from kkv_analysis.blocks.actuator import ActuatorParams
from kkv_analysis.closed_loop import build_closed_loop
from kkv_analysis.linear.operating_point import MarginSettings, analyse_operating_point, worst_margins
from kkv_analysis.scenario import Scenario
from kkv_analysis.simulation import simulate

K_P, K_D = 4.0, 5.0


def pd_law(t, x, u, params):
    """u = -K_P (xi - xi_d) - K_D omega; the inputs arrive in the order of ``inputs=`` below."""
    xi, omega, xi_d = u[0:3], u[3:6], u[6:9]
    return -K_P * (xi - xi_d) - K_D * omega


names = lambda base: [f"{base}[{i}]" for i in range(3)]  # noqa: E731
pd = ct.nlsys(None, pd_law, inputs=names("xi") + names("omega") + names("xi_d"), outputs=names("u"), name="pd")

scenario = Scenario(name="pd", t_final=10.0, actuator=ActuatorParams(kind="linear"))
loop = build_closed_loop(scenario, controller=pd)  # the paper's plant, observer and reference; your controller
run = simulate(scenario, loop=loop)
late = run.t >= 4.0  # the pitch command holds +10 deg from 0 to 5 s
err = np.degrees(np.max(np.abs(run.signal("xi[0]")[late & (run.t < 5.0)] - run.signal("xi_d[0]")[late & (run.t < 5.0)])))
print(f"PD: {run.outcome}; max |theta - theta_d| from 4 to 5 s = {err:.3f} deg")

# at rest at xi_d = 0 without the disturbance bias (disturbance="none"), where the plant is the double integrator
settings = MarginSettings(omega=np.logspace(-2, 3, 500), disturbance="none")
point = analyse_operating_point(scenario, reference_deg=(0.0, 0.0, 0.0), settings=settings, loop=loop)
print(f"operating point at rest: {point.status}; largest closed-loop pole real part {point.max_real_pole:.4f} 1/s")
for ch, rec in zip(point.input["channels"], point.input["classical"]):
    pm = ", ".join(f"{p:.3f}" for p in rec["phase_margins_deg"])
    print(f"plant input {ch}: phase margin {pm} deg")
w = worst_margins(point)
print(f"disk margin at the plant input (multi-loop, balanced): alpha = {w['disk_alpha_multi_input']:.4f}")

"""Margins of your own plant and controller with the toolkit's margin functions (no KKV involved).

The loop is the classic L(s) = K P(s) with P(s) = 1 / (s (s + 1)) and K = 2: its phase margin is
arctan(1/ω_c) at the crossover |L(jω_c)| = 1, i.e. ω_c⁴ + ω_c² = 4, ω_c = 1.2496 rad/s, PM = 38.67°; the
gain margin is infinite (the phase never reaches −180°). The script prints what the toolkit computes
next to these hand values.

Run: ``python examples/margins_of_your_own_loop.py``.
"""

from __future__ import annotations

import math

import control

from kkv_analysis.linear.margins import classical_margins, disk_margin, simultaneous_disk_margin

P = control.tf([1.0], [1.0, 1.0, 0.0])
K = control.tf([2.0], [1.0])
L = K * P

wc = math.sqrt((-1 + math.sqrt(17)) / 2)  # omega^4 + omega^2 = 4
pm_hand = math.degrees(math.atan2(1.0, wc))
m = classical_margins(L)
print(f"status {m.status}; gain margin {m.gain_margin_db} dB; "
      f"phase margin {m.phase_margin_deg:.2f} deg at {m.phase_margin_frequency:.4f} rad/s "
      f"(by hand: {pm_hand:.2f} deg at {wc:.4f} rad/s)")
d = disk_margin(L)
print(f"balanced disk margin alpha = {d.alpha:.4f} at {d.frequency:.4f} rad/s: "
      f"gain {d.gain_margin_db:.2f} dB, phase {d.phase_margin_deg:.2f} deg")
io = simultaneous_disk_margin(P, K)
print(f"disk margin for input and output at once: alpha = {io.alpha:.4f}")

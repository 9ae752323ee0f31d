"""Scripted contact sequences for testing the CPG without a body model.

``virtual_ground_contacts`` runs the twin against a virtual ground per limb (a
flat floor at a limb-specific height, so some feet land early and some late),
adds lift-off chatter and an early-swing graze, and returns the contact signal
it produced, so the same sequence can be replayed into the FMU.
"""
from __future__ import annotations

import math

import numpy as np

from controllers.twin import SWING, PhaseResetCPGTwin

# ground height relative to the stance line, m: limb 1 high (early landing), limb 2 low
# (late foot), limb 3 at the line, limb 4 undulating +-4 mm
GROUND_OFFSET = (0.004, -0.006, 0.0, None)


def virtual_ground_contacts(duration: float = 5.0, step_size: float = 1e-4, chatter_time: float = 0.003,
                            **parameters) -> tuple[np.ndarray, PhaseResetCPGTwin]:
    """Return (contacts[n_steps, 4] bool, the twin after the run)."""
    twin = PhaseResetCPGTwin(step_size, **parameters)
    n_steps = int(round(duration / step_size))
    contacts = np.zeros((n_steps, 4), dtype=bool)
    z_line = -twin.p["hip_height"]
    swing_entry = [None] * 4
    prev_mode = list(twin.mode)
    for n in range(n_steps):
        t = (n + 1) * step_size
        c = [False] * 4
        for i in range(4):
            if twin.mode[i] == SWING and prev_mode[i] != SWING:
                swing_entry[i] = n
            off = GROUND_OFFSET[i] if GROUND_OFFSET[i] is not None else 0.004 * math.sin(2 * math.pi * 1.3 * t)
            c[i] = bool(twin.tip[i, 1] <= z_line + off + 1e-12)
            if swing_entry[i] is not None:
                k = n - swing_entry[i]
                if k * step_size < chatter_time:
                    c[i] = (k // 2) % 2 == 0          # lift-off chatter
                elif i == 3 and 150 <= k < 156:
                    c[i] = True                        # graze early in the swing
        prev_mode = list(twin.mode)
        contacts[n] = c
        twin.step(c)
    return contacts, twin

"""The one definition of the PhaseResetCPG FMU's variables.

build.py generates from this list both modelDescription.xml and the C header
``config.h`` (value references and the value-reference -> struct-field table
used by fmi2_framework.c), so the two cannot drift apart. The twin
(twin.py) takes its parameter names and defaults from here as well.

Equation numbers refer to Aoi, Yamashita & Tsuchiya, PRE 83, 061909 (2011).
Limbs: 1 right fore, 2 left fore, 3 right hind, 4 left hind.
"""
from __future__ import annotations

import hashlib
import math
import uuid
from dataclasses import dataclass
from typing import Union

MODEL_IDENTIFIER = "PhaseResetCPG"
MODEL_NAME = "PhaseResetCPG"
N_LIMBS = 4

# Units used by any Real variable: name -> SI base-unit exponents (FMI 2.0 BaseUnit).
UNITS: dict[str, dict[str, int]] = {
    "rad": {"rad": 1},
    "s": {"s": 1},
    "m": {"m": 1},
    "1/s": {"s": -1},
    "m/s": {"m": 1, "s": -1},
    "1": {},
}

Start = Union[float, int, bool, None]


@dataclass(frozen=True)
class Variable:
    name: str
    type: str          # "Real" | "Integer" | "Boolean"
    causality: str     # "parameter" | "input" | "output"
    variability: str   # "fixed" | "tunable" | "discrete" | "continuous"
    c_field: str       # member of CPGModel (model.h), e.g. "par.K[0][1]"
    unit: str          # Real: a key of UNITS; Integer/Boolean: informative only
    description: str
    start: Start = None

    @property
    def initial(self) -> str | None:
        if self.causality == "parameter":
            return "exact"
        if self.causality == "output":
            return "calculated"
        return None  # inputs: no initial attribute, start required


# Paper defaults (Eq. 9): K12 = K21 = K34 = K43 = 10 1/s, others 0;
# Delta*_12 = Delta*_34 = pi and Delta*_21 = Delta*_43 = -pi (consistent, = pi mod 2pi).
_K_DEFAULT = {(1, 2): 10.0, (2, 1): 10.0, (3, 4): 10.0, (4, 3): 10.0}
_DELTA_DEFAULT = {(1, 2): math.pi, (3, 4): math.pi, (2, 1): -math.pi, (4, 3): -math.pi}
# Trot-like start with Delta_12 = Delta_34 = pi: limb 1 just after AEP, limb 3 a quarter
# cycle later (Delta_13 = pi/2, walk), so with no coupling between girdles nothing moves Delta_13.
PHI0_DEFAULT = (math.pi / 2 + 0.1, 3 * math.pi / 2 + 0.1, 0.1, math.pi + 0.1)

LIMB_NAMES = {1: "right fore", 2: "left fore", 3: "right hind", 4: "left hind"}


def _build() -> list[Variable]:
    v: list[Variable] = []
    P = lambda *a, **k: v.append(Variable(*a, causality="parameter", **k))  # noqa: E731

    # --- tunable parameters: a study may change them between steps ---
    P("T_sw", "Real", variability="tunable", c_field="par.T_sw", unit="s", start=0.1,
      description="swing duration when LP = AEP (Eq. 3)")
    P("T_st", "Real", variability="tunable", c_field="par.T_st", unit="s", start=0.3,
      description="stance duration when LP = AEP (Eq. 3); sets omega and beta")
    P("D", "Real", variability="tunable", c_field="par.D", unit="m", start=0.056,
      description="distance AEP-PEP after the stride ramp (Sec. II B 2)")
    for i in range(1, 5):
        for j in range(1, 5):
            P(f"K_{i}_{j}", "Real", variability="tunable", c_field=f"par.K[{i-1}][{j-1}]",
              unit="1/s", start=_K_DEFAULT.get((i, j), 0.0),
              description=f"coupling gain K_{i}{j} >= 0 of Eq. 6")
    for i in range(1, 5):
        for j in range(1, 5):
            P(f"Delta_{i}_{j}", "Real", variability="tunable", c_field=f"par.Delta[{i-1}][{j-1}]",
              unit="rad", start=_DELTA_DEFAULT.get((i, j), 0.0),
              description=f"desired phase difference Delta*_{i}{j} of Eqs. 6, 9")
    P("ramp_time", "Real", variability="tunable", c_field="par.ramp_time", unit="s", start=3.0,
      description="stride ramp: D_eff grows as D (1 - cos(pi t/ramp_time))/2 from 0 (Sec. III A); 0 = no ramp")
    P("swing_height", "Real", variability="tunable", c_field="par.swing_height", unit="m", start=0.015,
      description="apex height of the swing curve above the stance line")
    P("hip_height", "Real", variability="tunable", c_field="par.hip_height", unit="m", start=0.14,
      description="depth of the stance line below the hip")
    P("x_offset", "Real", variability="tunable", c_field="par.x_offset", unit="m", start=0.0,
      description="forward shift of the stance-line centre from below the hip")
    P("descent_rate", "Real", variability="tunable", c_field="par.descent_rate", unit="m/s",
      start=math.pi * 0.015 / 0.1,
      description="late-foot descent speed below the stance line at dphi/dt = omega; "
                  "pi*swing_height/T_sw makes dz/dphi continuous at the AEP")
    P("debounce_time", "Real", variability="tunable", c_field="par.debounce_time", unit="s", start=0.005,
      description="contact must stay false this long in swing before a landing can count")
    P("arm_fraction", "Real", variability="tunable", c_field="par.arm_fraction", unit="1", start=0.5,
      description="swing must pass this fraction of phi_AEP (0.5 = apex) before a landing can count")

    # --- fixed parameters: structure of the leg and the start state ---
    for i in range(1, 5):
        P(f"phi0_{i}", "Real", variability="fixed", c_field=f"par.phi0[{i-1}]", unit="rad",
          start=PHI0_DEFAULT[i - 1],
          description=f"initial phase of limb {i} ({LIMB_NAMES[i]}) in [0, 2pi); >= phi_AEP starts in stance")
    P("l1", "Real", variability="fixed", c_field="par.l1", unit="m", start=0.08,
      description="upper link length for the inverse kinematics (Table I)")
    P("l2", "Real", variability="fixed", c_field="par.l2", unit="m", start=0.08,
      description="lower link length for the inverse kinematics (Table I)")
    P("reach_fraction", "Real", variability="fixed", c_field="par.reach_fraction", unit="1", start=0.99,
      description="commanded tip distance from the hip is limited to reach_fraction*(l1+l2)")
    P("internal_step", "Real", variability="fixed", c_field="par.internal_step", unit="s", start=0.0,
      description="RK4 step inside doStep; 0 = the communication step, else the step is split into "
                  "ceil(h/internal_step) equal substeps")
    P("knee_dir_fore", "Integer", variability="fixed", c_field="par.knee_dir_fore", unit="1", start=1,
      description="knee bending of limbs 1, 2 [-]: +1 knee forward (theta2 > 0), -1 backward")
    P("knee_dir_hind", "Integer", variability="fixed", c_field="par.knee_dir_hind", unit="1", start=-1,
      description="knee bending of limbs 3, 4 [-]: +1 knee forward (theta2 > 0), -1 backward")

    # --- inputs ---
    for i in range(1, 5):
        v.append(Variable(f"contact_{i}", "Boolean", "input", "discrete", f"in.contact[{i-1}]", "1",
                          f"true while the tip of limb {i} ({LIMB_NAMES[i]}) touches the ground [-]",
                          start=False))

    # --- outputs ---
    O = lambda *a, **k: v.append(Variable(*a, causality="output", **k))  # noqa: E731
    for i in range(1, 5):
        O(f"phase_{i}", "Real", variability="continuous", c_field=f"out.phase[{i-1}]", unit="rad",
          description=f"oscillator phase phi_{i} in [0, 2pi) (Eq. 2); 0 = PEP")
    for i in range(1, 5):
        for j in (1, 2):
            O(f"theta_ref_{i}_{j}", "Real", variability="continuous", c_field=f"out.theta_ref[{i-1}][{j-1}]",
              unit="rad", description=f"target theta*_{i}{j} of joint {j} ({'hip' if j == 1 else 'knee'}) "
                                      f"of limb {i} (Eq. 4)")
    for i in range(1, 5):
        O(f"tip_ref_{i}_x", "Real", variability="continuous", c_field=f"out.tip_x[{i-1}]", unit="m",
          description=f"commanded tip of limb {i} relative to its hip, forward")
        O(f"tip_ref_{i}_z", "Real", variability="continuous", c_field=f"out.tip_z[{i-1}]", unit="m",
          description=f"commanded tip of limb {i} relative to its hip, up")
    for i in range(1, 5):
        O(f"phi_land_{i}", "Real", variability="discrete", c_field=f"out.phi_land[{i-1}]", unit="rad",
          description=f"phase phi_land of limb {i} just before its last reset (Eq. 7)")
    O("D_eff", "Real", variability="continuous", c_field="out.D_eff", unit="m",
      description="current AEP-PEP distance after the stride ramp")
    for i in range(1, 5):
        O(f"stance_{i}", "Boolean", variability="discrete", c_field=f"out.stance[{i-1}]", unit="1",
          description=f"true while limb {i} is in its stance phase [-]")
    for i in range(1, 5):
        O(f"mode_{i}", "Integer", variability="discrete", c_field=f"out.mode[{i-1}]", unit="1",
          description=f"limb {i} pattern mode [-]: 0 stance, 1 swing, 2 late descent below the stance line")
    for i in range(1, 5):
        O(f"landings_{i}", "Integer", variability="discrete", c_field=f"out.landings[{i-1}]", unit="1",
          description=f"number of phase resets (Eq. 7) of limb {i} since initialization [-]")
    return v


VARIABLES: list[Variable] = _build()
BY_NAME: dict[str, Variable] = {v.name: v for v in VARIABLES}
VALUE_REFERENCE: dict[str, int] = {v.name: vr for vr, v in enumerate(VARIABLES)}
PARAMETER_DEFAULTS: dict[str, Start] = {v.name: v.start for v in VARIABLES if v.causality == "parameter"}
TUNABLE = frozenset(v.name for v in VARIABLES if v.causality == "parameter" and v.variability == "tunable")


def instantiation_token() -> str:
    """A GUID that changes whenever the variable definition changes."""
    digest = hashlib.sha256(repr(VARIABLES).encode()).hexdigest()
    return "{" + str(uuid.UUID(digest[:32])) + "}"

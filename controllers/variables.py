"""The one definition of the C controller FMUs' variables (PhaseResetCPG and KuramotoCPG).

build.py generates from these lists both modelDescription.xml and the C header
``config.h`` (value references and the value-reference -> struct-field table
used by fmi2_framework.c), so the two cannot drift apart. The twin
(twin.py) takes its parameter names and defaults from here as well.

Both FMUs share the C model (src/model.c); they differ only in two structural
flags written into config.h (phase resetting on/off, all-pairs coupling) and in
the parameters listed here: KuramotoCPG replaces the 16 ``K_i_j`` by one ``K_all``
and adds ``gait`` (a preset Delta*). MODELS maps each FMU name to its ModelDef.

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


def _standing_angles(depth: float = 0.14, l1: float = 0.08, l2: float = 0.08) -> dict[int, tuple[float, float]]:
    """Joint angles of each limb with its tip straight below the hip at ``depth`` (m), the default knees
    (fore forward, hind backward): the start values of the measured-angle inputs (the body's standing
    posture, body_exudyn.params.BodyParams.standing_angles)."""
    out = {}
    for i in range(1, 5):
        c2 = (depth * depth - l1 * l1 - l2 * l2) / (2 * l1 * l2)
        t2 = math.copysign(math.acos(max(-1.0, min(1.0, c2))), 1.0 if i <= 2 else -1.0)
        t1 = -math.atan2(l2 * math.sin(t2), l1 + l2 * math.cos(t2))
        out[i] = (t1, t2)
    return out


STANDING_ANGLES = _standing_angles()


# Gait presets of KuramotoCPG: offsets psi_i (rad) with Delta*_ij = psi_i - psi_j, so that
# [Delta_12 Delta_13 Delta_34] = [pi pi/2 pi] (walk), [pi pi pi] (trot), [pi 0 pi] (pace) (Sec. II B 3).
# Index 0 is "custom" (Delta_i_j as set). build.py writes this table into the FMU's config.h (CPG_GAIT_PSI),
# so model.c and this file cannot disagree.
GAITS = {1: "walk", 2: "trot", 3: "pace"}
GAIT_PSI = {1: (0.0, -math.pi, -math.pi / 2, -3 * math.pi / 2),
            2: (0.0, -math.pi, -math.pi, -2 * math.pi),
            3: (0.0, -math.pi, 0.0, -math.pi)}
KURAMOTO_DEFAULT_GAIT = 1
KURAMOTO_K_ALL = 10.0


def _build(variant: str = "PhaseResetCPG") -> list[Variable]:
    """The variable list of one FMU; *variant* is "PhaseResetCPG" or "KuramotoCPG"."""
    if variant not in ("PhaseResetCPG", "KuramotoCPG"):
        raise ValueError(f"unknown controller variant {variant!r}")
    kuramoto = variant == "KuramotoCPG"
    v: list[Variable] = []
    P = lambda *a, **k: v.append(Variable(*a, causality="parameter", **k))  # noqa: E731

    # --- tunable parameters: a study may change them between steps ---
    P("T_sw", "Real", variability="tunable", c_field="par.T_sw", unit="s", start=0.1,
      description="swing duration when LP = AEP (Eq. 3)")
    P("T_st", "Real", variability="tunable", c_field="par.T_st", unit="s", start=0.3,
      description="stance duration when LP = AEP (Eq. 3); sets omega and beta")
    P("D", "Real", variability="tunable", c_field="par.D", unit="m", start=0.056,
      description="distance AEP-PEP after the stride ramp (Sec. II B 2)")
    if kuramoto:
        P("gait", "Integer", variability="tunable", c_field="par.gait", unit="1", start=KURAMOTO_DEFAULT_GAIT,
          description="prescribed gait Delta* [-]: 1 walk [pi pi/2 pi], 2 trot [pi pi pi], 3 pace [pi 0 pi] "
                      "(= [Delta_12 Delta_13 Delta_34]); 0 = Delta_i_j as set")
        P("K_all", "Real", variability="tunable", c_field="par.K_all", unit="1/s", start=KURAMOTO_K_ALL,
          description="coupling gain K_ij >= 0 of Eq. 6, the same for every pair i != j (all-pairs coupling)")
        psi = GAIT_PSI[KURAMOTO_DEFAULT_GAIT]
        for i in range(1, 5):
            for j in range(1, 5):
                P(f"Delta_{i}_{j}", "Real", variability="tunable", c_field=f"par.Delta[{i-1}][{j-1}]",
                  unit="rad", start=psi[i - 1] - psi[j - 1],
                  description=f"desired phase difference Delta*_{i}{j} of Eq. 6, used only when gait = 0")
    else:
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
    # --- the contract's optional clamp feature (docs/controller-contract.md): extra Eq. 6 terms that hold
    # Delta_13 = Delta_24 at clamp_delta_13 while clamp_gain > 0 (the return-map studies, Fig. 7) ---
    P("clamp_gain", "Real", variability="tunable", c_field="par.clamp_gain", unit="1/s", start=0.0,
      description="gain of the clamp terms -K_c sin(phi_1 - phi_3 - clamp_delta_13) (and 3-1, 2-4, 4-2) added "
                  "to Eq. 6; 0 = no clamp")
    P("clamp_delta_13", "Real", variability="tunable", c_field="par.clamp_delta_13", unit="rad", start=math.pi,
      description="the Delta_13 (= Delta_24) the clamp holds while clamp_gain > 0")
    P("ramp_time", "Real", variability="tunable", c_field="par.ramp_time", unit="s", start=3.0,
      description="stride ramp: D_eff grows as D (1 - cos(pi t/ramp_time))/2 from 0 (Sec. III A); 0 = no ramp")
    P("swing_height", "Real", variability="tunable", c_field="par.swing_height", unit="m", start=0.015,
      description="apex height of the swing curve above the stance line")
    P("hip_height", "Real", variability="tunable", c_field="par.hip_height", unit="m", start=0.14,
      description="depth of the stance line below the hip")
    P("x_offset", "Real", variability="tunable", c_field="par.x_offset", unit="m", start=0.0,
      description="forward shift of the stance-line centre from below the hip")
    P("x_offset_fore", "Real", variability="tunable", c_field="par.x_offset_fore", unit="m", start=0.0,
      description="extra forward shift of the forelimbs' stance line (limbs 1, 2), added to x_offset")
    P("x_offset_hind", "Real", variability="tunable", c_field="par.x_offset_hind", unit="m", start=0.0,
      description="extra forward shift of the hindlimbs' stance line (limbs 3, 4), added to x_offset")
    P("descent_rate", "Real", variability="tunable", c_field="par.descent_rate", unit="m/s",
      start=math.pi * 0.015 / 0.1,
      description="late-foot descent speed below the stance line at dphi/dt = omega; "
                  "pi*swing_height/T_sw makes dz/dphi continuous at the AEP")
    P("debounce_time", "Real", variability="tunable", c_field="par.debounce_time", unit="s", start=0.005,
      description="contact must stay false this long in swing before a landing can count")
    P("arm_fraction", "Real", variability="tunable", c_field="par.arm_fraction", unit="1", start=0.5,
      description="swing must pass this fraction of phi_AEP (0.5 = apex) before a landing can count")
    # --- structural choices the paper leaves unstated (docs/cpg.md, "Unstated structure") ---
    P("landing_position", "Integer", variability="fixed", c_field="par.landing_position", unit="1", start=0,
      description="the landing position LP where the stance line starts (Sec. II B 2) [-]: 0 the commanded tip "
                  "at the touchdown, 1 the tip measured from the joint-angle inputs theta_i_j")
    P("late_foot", "Integer", variability="fixed", c_field="par.late_foot", unit="1", start=0,
      description="a swing past the AEP without a touchdown [-]: 0 straight down at descent_rate, 1 the closed "
                  "curve's lower arc (the upper arc mirrored) back to the PEP, 2 held at the AEP")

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
    for i in range(1, 5):
        for j in (1, 2):
            v.append(Variable(f"theta_{i}_{j}", "Real", "input", "continuous", f"in.theta[{i-1}][{j-1}]", "rad",
                              f"measured angle of joint {j} ({'hip' if j == 1 else 'knee'}) of limb {i}, used for "
                              f"the landing position when landing_position = 1",
                              start=STANDING_ANGLES[i][j - 1]))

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
          description=(f"phase of limb {i} at its last touchdown (no reset: the phase runs on)" if kuramoto
                       else f"phase phi_land of limb {i} just before its last reset (Eq. 7)"))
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
          description=(f"number of touchdowns (swing -> stance switches, no reset) of limb {i} since "
                       f"initialization [-]" if kuramoto else
                       f"number of phase resets (Eq. 7) of limb {i} since initialization [-]"))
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


@dataclass(frozen=True)
class ModelDef:
    """One C FMU on the framework (src/fmi2_framework.c, src/fw_model.h): its variables, and the
    structural flags of the built-in CPGs. A controller of your own defines one in its variables
    file (docs/writing-a-controller.md) with ``units`` for the units its Real variables use."""
    model_identifier: str
    description: str
    variables: tuple
    reset_enabled: bool = False   # built-in CPGs: Eq. 7 phase resetting at landing
    all_pairs: bool = False       # built-in CPGs: K_ij = K_all for every pair i != j, Delta* from a gait preset
    #: C statements on ``m`` (the model struct) that fix this FMU's structure after the defaults
    structure: tuple[str, ...] = ()
    #: unit -> SI base-unit exponents of the units used (default: UNITS above)
    units: tuple = ()

    def unit_table(self) -> dict[str, dict[str, int]]:
        return dict(self.units) if self.units else UNITS

    @property
    def value_reference(self) -> dict[str, int]:
        return {v.name: vr for vr, v in enumerate(self.variables)}

    def instantiation_token(self) -> str:
        if self.model_identifier == MODEL_IDENTIFIER:
            return instantiation_token()  # unchanged for PhaseResetCPG
        key = repr((self.model_identifier, self.reset_enabled, self.all_pairs, self.variables))
        digest = hashlib.sha256(key.encode()).hexdigest()
        return "{" + str(uuid.UUID(digest[:32])) + "}"


MODELS: dict[str, ModelDef] = {
    "PhaseResetCPG": ModelDef(
        "PhaseResetCPG",
        "Phase-resetting CPG of Aoi, Yamashita and Tsuchiya, PRE 83, 061909 (2011), Sec. II B",
        tuple(VARIABLES), reset_enabled=True, all_pairs=False,
        structure=("m->par.reset_enabled = 1", "m->par.all_pairs = 0")),
    "KuramotoCPG": ModelDef(
        "KuramotoCPG",
        "CPG of Aoi et al. (2011) without phase resetting: all-pairs coupling (Eq. 6) to a prescribed gait; "
        "touchdown switches swing to stance but leaves the phase alone (Sec. II D)",
        tuple(_build("KuramotoCPG")), reset_enabled=False, all_pairs=True,
        structure=("m->par.reset_enabled = 0", "m->par.all_pairs = 1")),
}

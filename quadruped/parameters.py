"""Composite parameters: one name a study sets, several unit parameters that must move together.

A screening or a calibration varies quantities, not always single parameters: the knee arrangement
sets the knee direction of both the body's initial posture and the controller's inverse
kinematics; the depth of the stance line must match the body's standing posture; the left-right
coupling of Eq. 9 has four gains. Each composite maps one value (a number, or a name for a
categorical one) to the unit parameters it sets. They are used by grid, nested, sensitivity and
calibrate studies (fixed within a run), not by ramps.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

#: The knee arrangements: (fore, hind) knee direction, +1 forward (theta2 > 0), -1 backward.
KNEES = {"mirrored": (1, -1), "forward": (1, 1), "backward": (-1, -1), "animal": (-1, 1)}
#: Total mass of one leg's two links (kg, Table I): leg_mass_split keeps it.
LEG_MASS = 0.2
#: kappa0 (kg m^2) of the post-hoc fit of docs/calibration.md: I_f + I_r, held constant.
KAPPA0_FIT = 0.0484
#: The conventions for kappa0 of Eq. 8 (body parameters kappa0_mode, kappa0_set): the paper says only
#: that kappa0 is "a constant". held: the fit's 0.0484 kg m^2 whatever the body; feet: the roll mode of
#: the halves rocking on their feet (the physical default); free: the free-free roll mode, legs locked;
#: axis: the halves with their legs turning about the waist axis, feet free; diagonal: the waist mode of
#: the body standing on a diagonal pair of feet, a trot's support (body_exudyn.waist_mode). With any
#: but "held" and kappa0_scale = 1, f is the natural frequency of the waist spring on that inertia.
KAPPA0_CONVENTIONS = {"held": (1.0, KAPPA0_FIT), "feet": (1.0, math.nan), "free": (0.0, math.nan),
                      "axis": (2.0, math.nan), "diagonal": (3.0, math.nan)}


@dataclass(frozen=True)
class Composite:
    name: str
    meaning: str
    set: Callable[[object], dict[str, dict[str, float]]]
    choices: tuple[str, ...] = field(default=())   # categorical when not empty
    unit: str = ""                                  # of a numeric value

    def values(self, value) -> dict[str, dict[str, float]]:
        if self.choices and value not in self.choices:
            raise ValueError(f"{self.name} = {value!r}: must be one of {', '.join(self.choices)}")
        if not self.choices and (isinstance(value, (bool, str)) or not isinstance(value, (int, float))):
            raise ValueError(f"{self.name} = {value!r}: must be a number")
        return self.set(value)


def _knees(v):
    fore, hind = KNEES[v]
    return {"body": {"knee_dir_fore": float(fore), "knee_dir_hind": float(hind)},
            "controller": {"knee_dir_fore": fore, "knee_dir_hind": hind}}


def _hip_height(v):
    v = float(v)
    return {"controller": {"hip_height": v}, "body": {"hip_height0": v, "stance_depth0": v}}


def _left_right(v):
    v = float(v)
    return {"controller": {"K_1_2": v, "K_2_1": v, "K_3_4": v, "K_4_3": v}}


def _leg_mass_split(v):
    v = float(v)
    if not 0 < v < 1:
        raise ValueError(f"body.leg_mass_split = {v!r}: the upper link's share must lie in (0, 1)")
    return {"body": {"m_upper": LEG_MASS * v, "m_lower": LEG_MASS * (1 - v)}}


def _kappa0(v):
    mode, value = KAPPA0_CONVENTIONS[v]
    return {"body": {"kappa0_mode": mode, "kappa0_set": value}}


#: The structural options the paper leaves unstated (issue 23; docs/cpg.md and docs/body.md):
#: categorical composites, so that a screening or a calibration can vary them like numbers.
LATE_FOOT = {"vertical": 0, "closed-curve": 1, "hold": 2}
LANDING_RULE = {"debounced": (0.005, 0.5), "any": (0.0, 0.0)}
HIP_POSITION = {"ends": 0.0, "com": 1.0}
LANDING_POSITION = {"commanded": 0, "measured": 1}


def _landing_position(v):
    return {"controller": {"landing_position": LANDING_POSITION[v]}}


#: The paper's stride timing (Sec. III A 1): T_sw = 0.1 s, T_st = 0.3 s (β = 0.75).
T_SW, T_ST = 0.1, 0.3


def _stride_scale(v):
    v = float(v)
    if not v > 0:
        raise ValueError(f"controller.stride_scale = {v!r}: must be > 0")
    return {"controller": {"T_sw": T_SW * v, "T_st": T_ST * v}}


def _late_foot(v):
    return {"controller": {"late_foot": LATE_FOOT[v]}}


def _landing_rule(v):
    debounce, arm = LANDING_RULE[v]
    return {"controller": {"debounce_time": debounce, "arm_fraction": arm}}


def _hip_position(v):
    return {"body": {"hip_x_mode": HIP_POSITION[v]}}


def _contact_damping(v):
    v = float(v)
    return {"body": {"D_TL_x": v, "D_TL_y": v, "D_TL_z": v}}


COMPOSITES: dict[str, Composite] = {c.name: c for c in (
    Composite("system.knees", "knee arrangement of body posture and controller IK together: mirrored (fore "
                              "forward, hind backward; the default), forward, backward, animal (fore backward, "
                              "hind forward)", _knees, tuple(KNEES)),
    Composite("system.hip_height", "depth of the stance line below the hip (controller.hip_height) and the "
                                   "body's standing posture at it (hip_height0, stance_depth0)", _hip_height,
              unit="m"),
    Composite("controller.K_lr", "the left-right coupling of Eq. 9: K_1_2 = K_2_1 = K_3_4 = K_4_3", _left_right,
              unit="1/s"),
    Composite("body.leg_mass_split", f"the upper link's share of a leg's {LEG_MASS} kg (m_upper = {LEG_MASS} s, "
                                     f"m_lower = {LEG_MASS} (1 - s))", _leg_mass_split, unit="1"),
    Composite("body.kappa0_convention", "which kappa0 Eq. 8 uses (times kappa0_scale): held at the fit's "
                                        f"{KAPPA0_FIT} kg m^2, the halves rocking on their feet, the free-free "
                                        "roll mode, the halves about the waist axis, or the waist mode on a "
                                        "diagonal pair of feet", _kappa0, tuple(KAPPA0_CONVENTIONS)),
    Composite("body.D_TL", "the contact damping of Eq. A8, the same in x, y and z (D_TL_x, D_TL_y, D_TL_z)",
              _contact_damping, unit="N s/m"),
    Composite("controller.stride_scale", f"the stride's duration scaled at fixed duty factor: T_sw = {T_SW} s x s, "
                                         f"T_st = {T_ST} s x s (the stride frequency divided by s, beta 0.75)",
              _stride_scale, unit="1"),
    Composite("controller.late_foot", "how a swing that passed the AEP without a touchdown goes on (built-in "
                                      "CPGs' late_foot): vertical (straight down, the default), closed-curve (the "
                                      "curve's lower arc back to the PEP), hold (at the AEP)", _late_foot,
              tuple(LATE_FOOT)),
    Composite("controller.landing_rule", "what counts as a landing for Eq. 7 (built-in CPGs' debounce_time, "
                                         "arm_fraction): debounced (5 ms off the ground and past the swing's apex, "
                                         "the default), any (any touchdown after one step in the air)",
              _landing_rule, tuple(LANDING_RULE)),
    Composite("system.landing_position", "where the stance line starts (built-in CPGs' landing_position): "
                                         "commanded (the commanded tip at the touchdown, the default), measured "
                                         "(the tip from the body's joint angles, which system.toml connects)",
              _landing_position, tuple(LANDING_POSITION)),
    Composite("body.hip_position", "where the hips sit fore-aft (body hip_x_mode): ends (the bodies' outer "
                                   "corners, the default), com (beside each half's COM)", _hip_position,
              tuple(HIP_POSITION)),
)}


def is_composite(full_name: str) -> bool:
    return full_name in COMPOSITES


def expand(full_name: str, value) -> dict[str, dict[str, float]]:
    """The unit parameters a composite sets: {unit: {parameter: value}}."""
    return COMPOSITES[full_name].values(value)

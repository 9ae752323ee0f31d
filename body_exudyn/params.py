"""Parameters of the two-body quadruped (paper Table I plus documented choices).

See docs/body.md for the physical reason behind every default.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

LIMBS = (1, 2, 3, 4)          # 1 RF, 2 LF, 3 RH, 4 LH (docs/controller-contract.md)
JOINTS = (1, 2)               # 1 hip pitch, 2 knee pitch
#: contact_mode values (docs/body.md, Contact modes): "stage" evaluates Eq. (A8) at every RK stage;
#: "step" once per step at the step's start state, held over the step (a zero-order hold of h)
CONTACT_MODES = {"stage": 0, "step": 1}


def joint_names(prefix: str) -> list[str]:
    return [f"{prefix}_{i}_{j}" for i in LIMBS for j in JOINTS]


@dataclass
class BodyParams:
    # ---- fixed: geometry and mass (Table I and documented choices) ----------
    m_body: float = 1.0          # kg, each of front and rear body (Table I)
    body_length: float = 0.10    # m (Table I)
    body_width: float = 0.10     # m (Table I)
    body_height: float = 0.04    # m, our choice (not in Table I); only enters the box inertia
    m_upper: float = 0.1         # kg (Table I)
    m_lower: float = 0.1         # kg (Table I)
    l_upper: float = 0.08        # m (Table I)
    l_lower: float = 0.08        # m (Table I)
    link_radius: float = 0.005   # m, links are solid cylinders of this radius (inertia only)
    hip_z: float = 0.0           # m, hip height above the body COM plane (hips at the corners)
    hip_x_mode: float = 0.0      # where the hips sit fore-aft (the Appendix gives r_FB^i, r_RB^i without
                                 # values): 0 at the body's outer ends (front of the front body, back of the
                                 # rear body), 1 under each half's COM
    waist_z: float = 0.0         # m, waist-axis height above the body COM plane
    gravity: float = 9.81        # m/s^2, along -z
    # ---- initial posture (fixed) ---------------------------------------------
    hip_height0: float = 0.14    # m, initial hip height above ground; default tips touch ground
    stance_depth0: float = 0.14  # m, initial tip depth below the hip (2-link IK, tip under hip)
    knee_dir_fore: float = 1.0   # +1: fore knees forward (theta2 > 0), -1 backward (as the CPG)
    knee_dir_hind: float = -1.0  # -1: hind knees backward (theta2 < 0) (docs/cpg.md defaults)
    # ---- tunable -------------------------------------------------------------
    kappa0_mode: float = 1.0     # which roll mode f is the natural frequency of (Eq. 8): 0 free-free,
                                 # 1 on the feet, 2 about the waist axis, 3 on a diagonal pair of feet
                                 # (legs locked), 1 halves rocking on their feet (docs/body.md)
    kappa0_set: float = math.nan  # kg m^2, kappa0 of Eq. (8) given directly; NaN: computed by kappa0_mode
    kappa0_scale: float = 1.0    # -, kappa0 = kappa0_scale x (kappa0_set, or the kappa0_mode value)
    f: float = 3.0               # Hz, waist natural frequency, Eq. (8)
    zeta0: float = 1.0           # -, waist damping ratio, Eq. (8) (paper: 1.0)
    kappa_leg: float = 10.0      # N m/rad, shared limb P gain, Eq. (4); calibrated (docs/calibration.md)
    sigma_leg: float = 0.1       # N m s/rad, shared limb D gain, Eq. (4); calibrated
    kappa_hip: float = math.nan  # N m/rad, P gain of the four hips (joint 1); NaN: kappa_leg
    kappa_knee: float = math.nan  # N m/rad, P gain of the four knees (joint 2); NaN: kappa_leg
    sigma_hip: float = math.nan  # N m s/rad, D gain of the hips; NaN: sigma_leg
    sigma_knee: float = math.nan  # N m s/rad, D gain of the knees; NaN: sigma_leg
    K_TL_x: float = 1.0e5        # N/m, Eq. (A8); tangential, stiff so tips rarely slip (docs/body.md)
    K_TL_y: float = 1.0e5
    K_TL_z: float = 3.0e4
    D_TL_x: float = 300.0        # N s/m, Eq. (A8)
    D_TL_y: float = 300.0
    D_TL_z: float = 300.0
    contact_on: float = 1.0      # 1: ground contact active, 0: off (tests, benchmark)
    contact_mode: float = 0.0    # CONTACT_MODES: 0 "stage" (every RK stage), 1 "step" (held over the step)
    fall_height: float = 0.02    # m, StepFailed('fall') if a hip or a body origin is below this
    # per-joint gains / initial angles: NaN = use kappa_leg / sigma_leg / IK posture
    joint: dict = field(default_factory=dict)

    FIXED = ("m_body", "body_length", "body_width", "body_height", "m_upper", "m_lower",
             "l_upper", "l_lower", "link_radius", "hip_z", "hip_x_mode", "waist_z", "gravity",
             "hip_height0", "stance_depth0", "knee_dir_fore", "knee_dir_hind", "kappa0_mode",
             "kappa0_set", "kappa0_scale", "contact_mode")
    TUNABLE = ("f", "zeta0", "kappa_leg", "sigma_leg", "kappa_hip", "kappa_knee", "sigma_hip", "sigma_knee",
               "K_TL_x", "K_TL_y", "K_TL_z",
               "D_TL_x", "D_TL_y", "D_TL_z", "contact_on", "fall_height")

    # ---- derived --------------------------------------------------------------
    def kappa(self, i: int, j: int) -> float:
        """P gain of joint j of limb i (Eq. 4): kappa_i_j, else kappa_hip / kappa_knee, else kappa_leg."""
        v = self.joint.get(f"kappa_{i}_{j}", math.nan)
        by_type = self.kappa_hip if j == 1 else self.kappa_knee
        return v if not math.isnan(v) else (by_type if not math.isnan(by_type) else self.kappa_leg)

    def sigma(self, i: int, j: int) -> float:
        """D gain of joint j of limb i (Eq. 4): sigma_i_j, else sigma_hip / sigma_knee, else sigma_leg."""
        v = self.joint.get(f"sigma_{i}_{j}", math.nan)
        by_type = self.sigma_hip if j == 1 else self.sigma_knee
        return v if not math.isnan(v) else (by_type if not math.isnan(by_type) else self.sigma_leg)

    def standing_angles(self, i: int = 1) -> tuple[float, float]:
        """2-link IK for limb i: tip straight below the hip at depth stance_depth0; knee
        forward (theta2 > 0, contract convention) if the limb's knee_dir is +1, else backward."""
        d, l1, l2 = self.stance_depth0, self.l_upper, self.l_lower
        c2 = (d * d - l1 * l1 - l2 * l2) / (2 * l1 * l2)
        c2 = min(1.0, max(-1.0, c2))
        kd = self.knee_dir_fore if i in (1, 2) else self.knee_dir_hind
        t2 = math.copysign(math.acos(c2), kd)
        # tip x = -l1 sin t1 - l2 sin(t1+t2) = 0
        t1 = -math.atan2(l2 * math.sin(t2), l1 + l2 * math.cos(t2))
        return t1, t2

    def theta0(self, i: int, j: int) -> float:
        v = self.joint.get(f"theta0_{i}_{j}", math.nan)
        return self.standing_angles(i)[j - 1] if math.isnan(v) else v


def check_value(name: str, value: float) -> str | None:
    """Return an error message for a bad parameter value, else None."""
    positive = {"m_body", "m_upper", "m_lower", "body_length", "body_width", "body_height",
                "l_upper", "l_lower", "link_radius", "f", "stance_depth0", "hip_height0", "kappa0_scale"}
    nonneg = {"zeta0", "kappa_leg", "sigma_leg", "K_TL_x", "K_TL_y", "K_TL_z",
              "D_TL_x", "D_TL_y", "D_TL_z", "gravity", "fall_height"}
    try:
        v = float(value)
    except (TypeError, ValueError):
        return f"parameter '{name}' must be a number, got {value!r}"
    if math.isnan(v) and not name.startswith(("kappa_", "sigma_", "theta0_")) and name != "kappa0_set" \
            or math.isnan(v) and name in ("kappa_leg", "sigma_leg"):
        return f"parameter '{name}' must not be NaN"
    if math.isinf(v):
        return f"parameter '{name}' must be finite, got {v}"
    if name in positive and not v > 0:
        return f"parameter '{name}' must be > 0, got {v}"
    if (name in nonneg or name.startswith(("kappa_", "sigma_"))) and v < 0:
        return f"parameter '{name}' must be >= 0, got {v}"
    if name == "kappa0_set" and not (math.isnan(v) or v > 0):
        return f"parameter 'kappa0_set' must be > 0 (or NaN: computed), got {v}"
    if name == "kappa0_mode" and v not in (0.0, 1.0, 2.0, 3.0):
        return (f"parameter 'kappa0_mode' must be 0 (free-free roll mode), 1 (halves on their feet), 2 (halves "
                f"about the waist axis) or 3 (the waist mode on a diagonal pair of feet), got {v}")
    if name == "hip_x_mode" and v not in (0.0, 1.0):
        return f"parameter 'hip_x_mode' must be 0 (hips at the bodies' outer ends) or 1 (under each half's COM), got {v}"
    if name in ("knee_dir_fore", "knee_dir_hind") and v not in (1.0, -1.0):
        return f"parameter '{name}' must be +1 or -1, got {v}"
    if name == "contact_mode" and v not in (0.0, 1.0):
        return (f"parameter 'contact_mode' must be 0 / \"stage\" (contact at every RK stage) or 1 / \"step\" "
                f"(contact once per step, held over the step), got {v}")
    if name == "contact_on" and v not in (0.0, 1.0):
        return f"parameter '{name}' must be 0 or 1, got {v}"
    return None

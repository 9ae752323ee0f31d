"""The paper's rules and reference values, in one place.

Aoi, Yamashita & Tsuchiya, "Hysteresis in the gait transition of a quadruped investigated using
simple body mechanical and oscillator network models", Phys. Rev. E 83, 061909 (2011). Equation
numbers are the paper's.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

TWO_PI = 2 * math.pi

#: Δ13 (rad) of the gaits the paper reports (Sec. III A): trot 3.1, walk 2.7, pace 0.6.
GAIT_DELTA_13 = {"trot": 3.1, "walk": 2.7, "pace": 0.6}

#: Gait windows on Δ13 (rad), [low, high): each reaches halfway to its neighbour's paper value.
GAIT_WINDOWS: dict[str, tuple[float, float]] = {"walk": (2.3, 2.9), "trot": (2.9, 3.5), "pace": (0.0, 1.2)}

#: The walk/trot band of Δ13 (rad) where the f- and β-transitions happen (Figs. 5-7).
WALK_TROT_BAND = (2.3, 3.6)

#: (quantity, the paper's statement), Sec. III and Figs. 5-7: the rows of every scorecard.
REFERENCE = [
    ("Trot Δ13", "3.1 rad"), ("Walk Δ13", "2.7 rad"), ("Pace Δ13", "0.6 rad"),
    ("Trot → walk as f increases", "f ≈ 3.0"), ("Walk → trot as f decreases", "f ≈ 2.3"),
    ("Trot stable", "f 2.0–2.92"), ("Walk stable", "f 2.33–3.2"),
    ("Hysteresis in β at f = 2.6", "between 0.745 and 0.756"), ("Pace", "barely changes with f"),
]

#: The paper's numbers behind REFERENCE, for verdicts: value and the tolerance we accept.
#: A value is a number, or a (low, high) range for the quantities the paper states as a range
#: (the tolerance then widens each end); "pace_f_change" is the most Δ13 (rad) may vary over f
#: for pace to count as "barely changing".
TARGETS = {
    "trot_delta_13": (3.1, 0.15), "walk_delta_13": (2.7, 0.15), "pace_delta_13": (0.6, 0.15),
    "trot_to_walk_f": (3.0, 0.3), "walk_to_trot_f": (2.3, 0.23),
    "trot_stable_f": ((2.0, 2.92), 0.1), "walk_stable_f": ((2.33, 3.2), 0.1),
    "beta_hysteresis": ((0.745, 0.756), 0.0), "pace_f_change": (0.0, 0.15),
}


@dataclass(frozen=True)
class Quantity:
    """One of the paper's measured quantities: a row of every scorecard."""
    key: str          # the TARGETS key
    label: str        # the REFERENCE label
    paper: str        # the paper's statement
    unit: str         # of the value ("rad", "" for f and β)
    where: str        # where in the paper

    @property
    def target(self) -> tuple:
        return TARGETS[self.key]


#: REFERENCE with its targets and where the paper says it, in REFERENCE's order.
QUANTITIES: list[Quantity] = [
    Quantity(k, label, paper, unit, where) for (label, paper), (k, unit, where) in zip(REFERENCE, [
        ("trot_delta_13", "rad", "Sec. III A 1, Fig. 5a"), ("walk_delta_13", "rad", "Sec. III A 1, Fig. 5a"),
        ("pace_delta_13", "rad", "Sec. III A 1, Fig. 5a"), ("trot_to_walk_f", "", "Sec. III A 1, Fig. 5"),
        ("walk_to_trot_f", "", "Sec. III A 1, Fig. 5"), ("trot_stable_f", "", "Sec. III B, Fig. 7b"),
        ("walk_stable_f", "", "Sec. III B, Fig. 7b"), ("beta_hysteresis", "", "Sec. III A 2, Fig. 6"),
        ("pace_f_change", "rad", "Sec. III A 1, Fig. 5a")])]

#: A quantity the nested study (Fig. 8) measures besides REFERENCE's: the paper gives no numbers.
FIG8 = Quantity("body_hysteresis", "Hysteresis as body mass, length, width change",
                "occurs similarly; the transition f moves", "", "Sec. III C, Fig. 8")

#: The verdicts of a scorecard row.
WITHIN, OUTSIDE, NOT_MEASURED, UNSETTLED = "within tolerance", "outside", "not measured", "unsettled"
VERDICTS = (WITHIN, OUTSIDE, UNSETTLED, NOT_MEASURED)

#: Human names and units of the swept and nested parameters (axis labels, table headers).
PARAMETER_LABELS = {
    "body.f": "waist stiffness f (Hz)", "controller.beta": "duty factor β", "controller.T_st": "stance T_st (s)",
    "body.m_body": "body mass (kg)", "body.body_length": "body length (m)", "body.body_width": "body width (m)",
    "controller.Delta_1_3": "desired Δ*13 (rad)",
}

#: Limb names (Sec. II A): 1 right fore, 2 left fore, 3 right hind, 4 left hind.
LIMB_NAMES = {1: "RF", 2: "LF", 3: "RH", 4: "LH"}


def parameter_label(name: str) -> str:
    """'waist stiffness f (Hz)' for 'body.f'; the bare name after the unit for others."""
    return PARAMETER_LABELS.get(name, name.split(".", 1)[-1] if name else "")


def duty_factor(T_sw: float, T_st: float) -> float:
    """β = T_st / (T_sw + T_st) (Eq. 3)."""
    return T_st / (T_sw + T_st)


def stance_duration(beta: float, T_sw: float) -> float:
    """T_st for a duty factor β at swing duration T_sw (Eq. 3 solved for T_st); β in (0, 1)."""
    if not 0 < beta < 1:
        raise ValueError(f"duty factor β = {beta!r} must lie strictly between 0 and 1 (Eq. 3)")
    return beta * T_sw / (1.0 - beta)


def stance_duration_values(beta: float, T_sw: float) -> dict[str, float]:
    """{T_st: …} for a ramp of β (cosim.config.Ramp.via)."""
    return {"T_st": stance_duration(beta, T_sw)}


def phi_aep(T_sw: float, T_st: float) -> float:
    """φ_AEP = 2π(1 − β) (Sec. II B 2)."""
    return TWO_PI * (1.0 - duty_factor(T_sw, T_st))


def initial_phases(delta_13: float, phi_1: float = math.pi) -> dict[str, float]:
    """Initial phases φ0_1..4 with Δ12 = Δ34 = π (Eq. 9) and the given Δ13 (Eq. 5), each in [0, 2π):
    φ0_1 = φ_1, φ0_2 = φ_1 − π, φ0_3 = φ_1 − Δ13, φ0_4 = φ_1 − Δ13 − π (mod 2π)."""
    p1 = phi_1 % TWO_PI
    p3 = (p1 - delta_13) % TWO_PI
    return {"phi0_1": p1, "phi0_2": (p1 - math.pi) % TWO_PI, "phi0_3": p3, "phi0_4": (p3 - math.pi) % TWO_PI}


#: When Δ13 is read at a right-hindlimb touchdown ([analysis] delta_13_reading). The paper: Δ13 is
#: "plotted at foot contact of the right hindlimb" (Fig. 5); at that instant Eq. (7) resets φ3 to its
#: landing phase, so "at foot contact" has two readings:
#:
#: * ``after_reset`` (the default): φ1 − φ3 once φ3 has been reset. φ3 is then the same constant at
#:   every RH landing, so Δ13 is a function of the other oscillators' state alone: the value at one
#:   landing determines the next, which is what makes Fig. 7's return map P(Δ13) a one-dimensional
#:   Poincaré map on the section "RH touches down". It is also the touchdown-timing measure of the gait
#:   literature: with LF reset at its own landing, φ1 − φ3 after the reset is 2π times the RH landing's
#:   lag behind the LF landing in units of the stride.
#: * ``before_reset``: φ1 − φ3 an instant before the reset, which adds φ3's own lateness (the swing
#:   being cut short or lengthened by the contact) to the measure. Recorded in every events table
#:   (``delta_13_before_reset``) so that a study can be re-read this way without being rerun.
DELTA_13_READINGS = ("after_reset", "before_reset")
DEFAULT_DELTA_13_READING = "after_reset"
#: what each reading is called in reports
READING_TEXT = {"after_reset": "read at each RH touchdown after φ3's reset (Eq. 7)",
                "before_reset": "read at each RH touchdown just before φ3's reset (Eq. 7)"}

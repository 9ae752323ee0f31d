"""Gait analysis on the recorded events (pandas).

All phase differences are Δ_ij = φ_i − φ_j wrapped to [0, 2π) (paper, Eq. 5); the
paper plots Δ13 at each touchdown of the right hindlimb, limb 3 (Figs. 5-7).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd

TWO_PI = 2 * math.pi

from .paper import GAIT_WINDOWS  # noqa: E402  (one definition: quadruped/paper.py)
from .paper import DEFAULT_DELTA_13_READING, DELTA_13_READINGS, READING_TEXT  # noqa: E402,F401


def with_reading(events: pd.DataFrame, reading: str = DEFAULT_DELTA_13_READING) -> pd.DataFrame:
    """The events with ``delta_13``, ``delta_12`` and ``delta_34`` as ``reading`` reads them (the
    columns every analysis uses); the after-reset values stay in ``delta_*_after_reset``. Events
    recorded before the before-reset columns existed cannot be read before the reset: an error."""
    if reading not in DELTA_13_READINGS:
        raise ValueError(f"delta_13_reading = {reading!r}: must be one of {', '.join(DELTA_13_READINGS)}")
    if reading == "after_reset" or not len(events):
        return events
    if "delta_13_before_reset" not in events:
        raise ValueError("delta_13_reading = 'before_reset': these events have no delta_13_before_reset column "
                         "(recorded by an older version); rerun the study")
    ev = events.copy()
    for k in ("delta_13", "delta_12", "delta_34"):
        if f"{k}_before_reset" in ev:
            ev[f"{k}_after_reset"] = ev[k]
            ev[k] = ev[f"{k}_before_reset"]
    return ev


def circ_diff(a, b):
    """Signed difference a − b on the circle, in [−π, π)."""
    return (np.asarray(a) - np.asarray(b) + math.pi) % TWO_PI - math.pi


def circ_mean(x) -> float:
    x = np.asarray(x, dtype=float)
    return float(np.mod(np.arctan2(np.sin(x).mean(), np.cos(x).mean()), TWO_PI))


def delta13_series(events: pd.DataFrame, limb: int = 3) -> pd.DataFrame:
    """Δ13 at each landing of ``limb`` (default 3, the right hindlimb, as in Figs. 5-7)."""
    ev = events[events["limb"] == limb]
    cols = [c for c in ("run_id", "t", "delta_13", "delta_12", "delta_34") if c in ev.columns]
    return ev[cols + [c for c in ev.columns if c not in cols and c.startswith(("body.", "controller."))]] \
        .reset_index(drop=True)


@dataclass(frozen=True)
class Convergence:
    converged: bool
    value: float      # circular mean of the last n strides, rad
    spread: float     # max circular deviation from that mean over the last n strides, rad
    strides: int
    drift: float = float("nan")   # least-squares trend of the last n strides, rad per stride


def convergence(delta13: pd.Series | np.ndarray, n_strides: int = 10, tol: float = 0.05) -> Convergence:
    """Converged when the last ``n_strides`` values all lie within ``tol`` rad of their circular mean
    and their trend moves them by less than ``tol``/2 over the window: a slow drift (near the walk
    branch 0.003-0.009 rad a stride, issue 23) is not an attractor reached, however small its spread."""
    x = np.asarray(delta13, dtype=float)
    if len(x) < n_strides:
        return Convergence(False, float("nan"), float("nan"), len(x))
    tail = x[-n_strides:]
    m = circ_mean(tail)
    dev = circ_diff(tail, m)
    spread = float(np.abs(dev).max())
    k = np.arange(n_strides, dtype=float)
    drift = float(np.polyfit(k, dev, 1)[0]) if n_strides > 1 else 0.0
    return Convergence(spread < tol and abs(drift) * n_strides < tol / 2, m, spread, len(x), drift)


def gait_label(delta13: float, windows: dict[str, tuple[float, float]] | None = None) -> str:
    """'trot', 'walk', 'pace' or 'other' from a (converged) Δ13 in rad."""
    w = windows or GAIT_WINDOWS
    d = float(np.mod(delta13, TWO_PI))
    for name, (lo, hi) in w.items():
        if lo <= d < hi:
            return name
    return "other"


def stride_table(events: pd.DataFrame) -> pd.DataFrame:
    """Per landing: stride period, stance and swing durations of the previous stride, duty factor.

    The previous stance of limb i runs from its previous landing to the lift-off before this landing.
    """
    ev = events.sort_values(["run_id", "limb", "t"] if "run_id" in events else ["limb", "t"]).copy()
    ev["stride_s"] = ev["t"] - ev["t_prev_land"]
    ev["stance_s"] = ev["t_prev_liftoff"] - ev["t_prev_land"]
    ev["swing_s"] = ev["t"] - ev["t_prev_liftoff"]
    ok = (ev["stance_s"] > 0) & (ev["swing_s"] > 0)
    ev = ev[ok]
    ev["duty_factor"] = ev["stance_s"] / ev["stride_s"]
    ev["stride_frequency_hz"] = 1.0 / ev["stride_s"]
    return ev


#: Left and right limbs of a pair are in antiphase when the left one's touchdowns and its lift-offs
#: each lie half a stride after the right one's within 5 % of the stride (0.1 π rad): the tolerance
#: of Hildebrand's symmetrical gaits (footfalls of a pair "evenly spaced in time", 50 ± 5 % of the
#: cycle). The paper's walk, trot and pace are all symmetrical gaits with Δ12 = Δ34 = π (Eq. 9,
#: Sec. II B 3); a state whose pairs are not in antiphase in touchdown and lift-off (a body leaning
#: on one side, one side's stances twice the other's) is none of them, whatever its Δ13.
ANTIPHASE_TOL_RAD = 0.1 * math.pi
#: The gait label of a settled state whose left-right pairs are not in antiphase.
ASYMMETRIC = "asymmetric"


def pair_lags(delta_lr: float, beta_right: float, beta_left: float) -> tuple[float, float]:
    """The touchdown and lift-off phase lags (rad, [0, 2π)) of a left limb after its right partner: the
    touchdown lag is Δ_lr (Δ12 or Δ34, Eq. 5), the lift-off lag Δ_lr + 2π (β_left − β_right)."""
    return float(np.mod(delta_lr, TWO_PI)), float(np.mod(delta_lr + TWO_PI * (beta_left - beta_right), TWO_PI))


def in_antiphase(delta_lr: float, beta_right: float, beta_left: float, tol: float = ANTIPHASE_TOL_RAD) -> bool:
    """Whether a left-right pair is in antiphase in touchdown and in lift-off (ANTIPHASE_TOL_RAD)."""
    if not all(np.isfinite([delta_lr, beta_right, beta_left])):
        return False
    return all(abs(float(circ_diff(lag, math.pi))) <= tol for lag in pair_lags(delta_lr, beta_right, beta_left))


def gait_summary(events: pd.DataFrame, n_strides: int = 10, tol: float = 0.05, skip_s: float = 0.0,
                 windows: dict | None = None) -> pd.DataFrame:
    """One row per run over its last ``n_strides`` strides: the settled Δ13 and its spread, the gait,
    Δ12 and Δ34 (circular means at the right hindlimb's landings), each leg's measured duty factor
    (its stance share of the stride, from the contact flags), whether both left-right pairs are in
    antiphase (in_antiphase), the body's roll (mean and extremes of euler_1 at those landings, deg)
    and the stride frequency.

    The gait is 'unsettled' until Δ13 settles (convergence), ASYMMETRIC when it settled but a pair is
    not in antiphase, else the label of its Δ13 window (gait_label)."""
    rows = []
    groups = events.groupby("run_id") if "run_id" in events.columns else [("", events)]
    for rid, ev in groups:
        ev = ev[ev["t"] >= skip_s]
        series = delta13_series(ev)
        d = series["delta_13"].to_numpy()
        c = convergence(d, n_strides, tol)
        st = stride_table(ev)
        tail = st[st["t"] >= st["t"].max() - n_strides * 0.4] if len(st) else st
        recent = series.iloc[-n_strides:] if len(series) else series
        d12 = circ_mean(recent["delta_12"]) if "delta_12" in recent and len(recent) else float("nan")
        d34 = circ_mean(recent["delta_34"]) if "delta_34" in recent and len(recent) else float("nan")
        duty = {i: float(tail.loc[tail["limb"] == i, "duty_factor"].mean()) if len(tail) else float("nan")
                for i in (1, 2, 3, 4)}
        symmetric = in_antiphase(d12, duty[1], duty[2]) and in_antiphase(d34, duty[3], duty[4])
        lim3 = ev[ev["limb"] == 3].iloc[-n_strides:]
        roll = np.degrees(lim3["euler_1"].to_numpy(float)) if "euler_1" in lim3 and len(lim3) else np.array([np.nan])
        if not c.converged:
            gait = "unsettled"
        elif not symmetric:
            gait = ASYMMETRIC
        else:
            gait = gait_label(c.value, windows)
        rows.append({"run_id": rid, "delta_13": c.value, "spread": c.spread, "drift_per_stride": c.drift,
                     "converged": c.converged, "gait": gait, "landings_limb3": len(d),
                     "delta_12": d12, "delta_34": d34, "antiphase": bool(symmetric),
                     **{f"duty_factor_{i}": duty[i] for i in (1, 2, 3, 4)},
                     "roll_deg": float(np.mean(roll)), "roll_min_deg": float(np.min(roll)),
                     "roll_max_deg": float(np.max(roll)),
                     "duty_factor": float(tail["duty_factor"].mean()) if len(tail) else float("nan"),
                     "stride_frequency_hz": float(tail["stride_frequency_hz"].mean()) if len(tail) else float("nan")})
    return pd.DataFrame(rows)


def footprint_intervals(events: pd.DataFrame) -> pd.DataFrame:
    """Stance intervals [start, end] per limb, for footprint (gait) diagrams (Figs. 4, 5b)."""
    st = stride_table(events)
    return pd.DataFrame({"limb": st["limb"], "start": st["t_prev_land"], "end": st["t_prev_liftoff"]}) \
        .reset_index(drop=True)

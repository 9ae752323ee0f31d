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


def convergence(delta13: pd.Series | np.ndarray, n_strides: int = 10, tol: float = 0.05) -> Convergence:
    """Converged when the last ``n_strides`` values all lie within ``tol`` rad of their circular mean."""
    x = np.asarray(delta13, dtype=float)
    if len(x) < n_strides:
        return Convergence(False, float("nan"), float("nan"), len(x))
    tail = x[-n_strides:]
    m = circ_mean(tail)
    spread = float(np.abs(circ_diff(tail, m)).max())
    return Convergence(spread < tol, m, spread, len(x))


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


def gait_summary(events: pd.DataFrame, n_strides: int = 10, tol: float = 0.05, skip_s: float = 0.0,
                 windows: dict | None = None) -> pd.DataFrame:
    """One row per run: converged Δ13, gait label, duty factor and stride frequency (last strides)."""
    rows = []
    groups = events.groupby("run_id") if "run_id" in events.columns else [("", events)]
    for rid, ev in groups:
        ev = ev[ev["t"] >= skip_s]
        d = delta13_series(ev)["delta_13"].to_numpy()
        c = convergence(d, n_strides, tol)
        st = stride_table(ev)
        tail = st[st["t"] >= st["t"].max() - n_strides * 0.4] if len(st) else st
        rows.append({"run_id": rid, "delta_13": c.value, "spread": c.spread, "converged": c.converged,
                     "gait": gait_label(c.value, windows) if c.converged else "unsettled",
                     "landings_limb3": len(d),
                     "duty_factor": float(tail["duty_factor"].mean()) if len(tail) else float("nan"),
                     "stride_frequency_hz": float(tail["stride_frequency_hz"].mean()) if len(tail) else float("nan")})
    return pd.DataFrame(rows)


def footprint_intervals(events: pd.DataFrame) -> pd.DataFrame:
    """Stance intervals [start, end] per limb, for footprint (gait) diagrams (Figs. 4, 5b)."""
    st = stride_table(events)
    return pd.DataFrame({"limb": st["limb"], "start": st["t_prev_land"], "end": st["t_prev_liftoff"]}) \
        .reset_index(drop=True)

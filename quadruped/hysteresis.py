"""Hysteresis instruments: converged Δ13 per dwell level, transition detection, return maps,
fixed points with stability (Figs. 5-7 of the paper).

All angles in rad. Δ13 is on the circle [0, 2π); differences use the signed circular
difference so that pace near 0 and near 2π is one gait.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd

from .analysis import circ_diff, circ_mean, gait_label

TWO_PI = 2 * math.pi


# ---- staircase ramps: one converged value per dwell level ------------------------------

def level_table(events: pd.DataFrame, runs: pd.DataFrame, levels_by_run: dict[str, list[dict]],
                h: float, n_last: int = 5, tol: float = 0.1) -> pd.DataFrame:
    """Per run and dwell level: the circular mean of Δ13 over the last ``n_last`` limb-3 landings
    of the level, its spread, and whether it settled (spread < ``tol``)."""
    rows = []
    for rid, levels in levels_by_run.items():
        ev = events[(events["run_id"] == rid) & (events["limb"] == 3)]
        run = runs[runs["run_id"] == rid].iloc[0]
        for k, lv in enumerate(levels):
            t0, t1 = lv["start_step"] * h, lv["end_step"] * h
            d = ev[(ev["t"] >= t0) & (ev["t"] < t1)]["delta_13"].to_numpy()[-n_last:]
            if len(d) == 0:
                continue
            m = circ_mean(d)
            spread = float(np.abs(circ_diff(d, m)).max())
            rows.append({"run_id": rid, "direction": run.get("direction", ""),
                         "initial_delta_13": run.get("initial_delta_13"), "level": k,
                         "settle": bool(lv.get("settle", False)), "value": lv["value"], "t_end": t1,
                         "delta_13": m, "spread": spread, "settled": spread < tol, "gait": gait_label(m)})
    return pd.DataFrame(rows)


#: A transition is a jump that stays (issue 23): the level values must move by at least this much
#: (rad; the paper's trot 3.1 -> walk 2.7 is 0.4) ...
TRANSITION_MIN_JUMP_RAD = 0.2
#: ... and stay on the new branch for at least this many levels (the jump's own level included): a
#: one-level dip that recovers is no transition.
TRANSITION_STAY_LEVELS = 3


def detect_transitions(levels: pd.DataFrame, min_jump: float = TRANSITION_MIN_JUMP_RAD, factor: float = 3.0,
                       stay_levels: int = TRANSITION_STAY_LEVELS) -> pd.DataFrame:
    """Transitions are jumps in converged Δ13 between consecutive dwell levels of one run that stay.

    A level-to-level change is a jump when it is larger than ``min_jump`` rad and than ``factor``
    times the median absolute change of that run (the slow drift of a branch); both levels must have
    settled. Consecutive jumps in the same sense are one transition (a jump spread over two levels).
    It counts only if the level values stay on the new branch for ``stay_levels`` levels from the
    jump's end (each closer, on the circle, to the value after the jump than to the value before):
    a dip that recovers, or a jump at the ramp's last level, is no transition. The transition
    point is the midpoint of the parameter values on either side of the jump's onset; ``sense``
    says whether Δ13 fell (e.g. the paper's trot 3.1 → walk 2.7) or rose. Gait labels before and
    after are reported but do not decide the transition.
    """
    cols = ["run_id", "direction", "from_value", "to_value", "at", "delta_before", "delta_after", "jump",
            "sense", "gait_before", "gait_after", "stayed_levels"]
    out = []
    if not len(levels):
        return pd.DataFrame(columns=cols)
    for rid, lv in levels[~levels["settle"]].groupby("run_id", sort=False):
        lv = lv.sort_values("level")
        d, v, ok = lv["delta_13"].to_numpy(), lv["value"].to_numpy(), lv["settled"].to_numpy()
        steps = np.array([float(circ_diff(d[k], d[k - 1])) for k in range(1, len(d))])
        if not len(steps):
            continue
        thr = max(min_jump, factor * float(np.median(np.abs(steps))))
        k = 1
        while k < len(d):
            st = steps[k - 1]
            if abs(st) > thr and ok[k] and ok[k - 1]:
                k1 = k
                while k1 + 1 < len(d) and ok[k1 + 1] and abs(steps[k1]) > thr and np.sign(steps[k1]) == np.sign(st):
                    k1 += 1
                a, b = k - 1, k1
                total = float(circ_diff(d[b], d[a]))
                # how many levels from the jump's end lie on the new branch, nearer d[b] than d[a]
                stayed = 0
                for j in range(b, len(d)):
                    if abs(float(circ_diff(d[j], d[b]))) < abs(float(circ_diff(d[j], d[a]))):
                        stayed += 1
                    else:
                        break
                if stayed >= stay_levels:
                    out.append({"run_id": rid, "direction": lv["direction"].iloc[0], "from_value": v[a],
                                "to_value": v[b], "at": 0.5 * (v[a] + v[a + 1]),  # the jump's onset
                                "delta_before": d[a], "delta_after": d[b], "jump": total,
                                "sense": "falls" if total < 0 else "rises", "gait_before": gait_label(d[a]),
                                "gait_after": gait_label(d[b]), "stayed_levels": stayed})
                    k = k1 + 1
                else:  # an excursion: the step back out of it is its end, not a transition of its own
                    k = b + stayed + 1
            else:
                k += 1
    return pd.DataFrame(out, columns=cols)


def branch_values(levels: pd.DataFrame, transitions: pd.DataFrame) -> dict[str, list[float]]:
    """Settled Δ13 on the branches either side of each walk/trot transition (by the run's data).

    In a run whose Δ13 falls at its transition, the levels before it are on the upper branch and
    those after on the lower branch; in a run whose Δ13 rises, the other way round. The paper's
    trot (3.1) is its upper branch and its walk (2.7) the lower one.
    """
    out: dict[str, list[float]] = {"upper": [], "lower": []}
    for _, tr in transitions.iterrows():
        lv = levels[(levels["run_id"] == tr["run_id"]) & ~levels["settle"] & levels["settled"]]
        before = lv[lv["value"] * (1 if tr["direction"] == "up" else -1)
                    <= tr["from_value"] * (1 if tr["direction"] == "up" else -1)]["delta_13"].tolist()
        after = lv[lv["value"] * (1 if tr["direction"] == "up" else -1)
                   >= tr["to_value"] * (1 if tr["direction"] == "up" else -1)]["delta_13"].tolist()
        hi, lo = (before, after) if tr["sense"] == "falls" else (after, before)
        out["upper"] += hi
        out["lower"] += lo
    return out


# ---- return maps -----------------------------------------------------------------------

def return_map_pairs(events: pd.DataFrame, runs: pd.DataFrame, param: str | None = None) -> pd.DataFrame:
    """Consecutive pairs (Δ13_n, Δ13_{n+1}) at limb-3 landings after each run's release.

    The first pair starts at the Δ13 actually reached at release, not the clamp target.
    """
    rows = []
    for _, run in runs.iterrows():
        rid = run["run_id"]
        rel = run.get("release_t")
        rel = 0.0 if rel is None or (isinstance(rel, float) and math.isnan(rel)) else float(rel)
        ev = events[(events["run_id"] == rid) & (events["limb"] == 3) & (events["t"] >= rel)]
        d = ev["delta_13"].to_numpy()
        value = run.get(f"sweep.{param}") if param else None
        for k in range(len(d) - 1):
            rows.append({"run_id": rid, "value": value, "n": k, "x": d[k], "y": d[k + 1],
                         "clamped_run": run.get("clamp_target_delta_13") is not None
                         and not (isinstance(run.get("clamp_target_delta_13"), float)
                                  and math.isnan(run.get("clamp_target_delta_13")))})
    return pd.DataFrame(rows, columns=["run_id", "value", "n", "x", "y", "clamped_run"])


@dataclass(frozen=True)
class FixedPoint:
    x: float           # rad
    slope: float       # P'(x*)
    slope_se: float    # standard error of the slope
    n: int             # points used
    stable: bool       # |P'| < 1 with two standard errors to spare
    ambiguous: bool    # the 2σ interval of the slope straddles ±1

    @property
    def gait(self) -> str:
        return gait_label(self.x)


def fixed_points(x: np.ndarray, y: np.ndarray, bandwidth: float = 0.15, grid: int = 720,
                 min_points: int = 8) -> list[FixedPoint]:
    """Fixed points of a 1-D circle map from scattered pairs y = P(x).

    The drift g(x) = circ_diff(y, x) is smoothed by a Gaussian kernel of ``bandwidth`` rad on a
    grid; each sign change from + to − or − to + of the smoothed drift is a crossing of the
    diagonal. The slope P' there is a weighted linear fit of y against x (unwrapped around the
    crossing) over points within one bandwidth, with its standard error. Crossings with fewer
    than ``min_points`` points within a bandwidth are not reported, and two crossings closer
    than half a bandwidth (a wiggle of the smoothed drift about zero, below the resolution)
    are both dropped.
    """
    x = np.mod(np.asarray(x, float), TWO_PI)
    y = np.asarray(y, float)
    if len(x) < min_points:
        return []
    g = circ_diff(y, x)
    xs = np.linspace(0, TWO_PI, grid, endpoint=False)
    dx = circ_diff(xs[:, None], x[None, :])
    w = np.exp(-0.5 * (dx / bandwidth) ** 2)
    wsum = w.sum(axis=1)
    support = wsum > 1e-3
    gs = np.where(support, (w * g).sum(axis=1) / np.maximum(wsum, 1e-300), np.nan)
    out = []
    for k in range(grid):
        a, b = gs[k], gs[(k + 1) % grid]
        if not (np.isfinite(a) and np.isfinite(b)) or a == 0 or np.sign(a) == np.sign(b):
            continue
        x0 = xs[k] + (TWO_PI / grid) * a / (a - b)
        near = np.abs(circ_diff(x, x0)) < bandwidth
        if near.sum() < min_points:
            continue
        xu = x0 + circ_diff(x[near], x0)
        yu = x0 + circ_diff(y[near], x0)
        A = np.c_[np.ones(near.sum()), xu - x0]
        coef, res, *_ = np.linalg.lstsq(A, yu, rcond=None)
        dof = max(1, near.sum() - 2)
        resid = yu - A @ coef
        s2 = float(resid @ resid) / dof
        cov = s2 * np.linalg.pinv(A.T @ A)
        slope, se = float(coef[1]), float(math.sqrt(max(cov[1, 1], 0.0)))
        stable = abs(slope) + 2 * se < 1
        ambiguous = (abs(slope) - 2 * se < 1) and not stable
        out.append(FixedPoint(float(np.mod(x0, TWO_PI)), slope, se, int(near.sum()), stable, ambiguous))
    close = set()
    for a in range(len(out)):
        b = (a + 1) % len(out)
        if a != b and abs(circ_diff(out[a].x, out[b].x)) < bandwidth / 2:
            close |= {a, b}
    return [fp for k, fp in enumerate(out) if k not in close]


def fixed_point_table(pairs: pd.DataFrame, bandwidth: float = 0.15) -> pd.DataFrame:
    """Fixed points per swept value (Fig. 7b): one row per diagonal crossing."""
    rows = []
    for value, p in pairs.groupby("value", dropna=False, sort=True):
        for fp in fixed_points(p["x"].to_numpy(), p["y"].to_numpy(), bandwidth):
            rows.append({"value": value, "delta_13": fp.x, "slope": fp.slope, "slope_se": fp.slope_se,
                         "points": fp.n, "stable": fp.stable, "ambiguous": fp.ambiguous, "gait": fp.gait})
    return pd.DataFrame(rows, columns=["value", "delta_13", "slope", "slope_se", "points", "stable", "ambiguous",
                                       "gait"])

"""What an identification wants of its metrics: a target (value, tolerance, weight) per metric, each
measured metric's error e_i in tolerances (circular for a Δ13), and the weighted distance D of a
parameter set (quadruped.identify's docstring)."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from .. import metrics as M
from ..analysis import circ_diff
from .space import IdentifyError

#: e_i of a metric that could not be measured
MISSING_ERROR = 10.0
#: the least |e_i| of a value that did not settle: its own outcome, never a hit (issue 23)
UNSETTLED_ERROR = 3.0
#: metrics whose value is a Δ13 (rad): their distance to a target is circular
ANGLE_KINDS = {"attractor", "fixed_points"}


@dataclass(frozen=True)
class Target:
    spec: M.MetricSpec
    value: float
    tol: float
    weight: float


def parse_targets(table: Any, where: str, required: bool) -> list[tuple[M.MetricSpec, Target | None]]:
    """Metric tables, each with a target (``value``, ``tol``, optional ``weight``): required for a
    calibration, optional for a sensitivity analysis (which then also ranks the distance to it)."""
    if not isinstance(table, dict) or not table:
        raise IdentifyError(where, "needs at least one metric, e.g. trot = {metric = \"attractor\", delta_13 = 3.1"
                                   + (", value = 3.1, tol = 0.15}" if required else "}")
                                   + ", or \"paper\" (the paper's targets, quadruped.metrics.PAPER_TARGETS)")
    out = []
    for name, spec in table.items():
        fld = f"{where}.{name}"
        if not isinstance(spec, dict):
            raise IdentifyError(fld, f"must be a table like {{metric = \"attractor\", ...}}, got {spec!r}")
        spec = dict(spec)
        has = [k for k in M.TARGET_KEYS if k in spec]
        target = None
        if required or has:
            try:
                value, tol = float(spec.pop("value")), float(spec.pop("tol"))
            except KeyError as e:
                raise IdentifyError(f"{fld}.{e.args[0]}", "missing (a target needs value and tol)") from None
            except (TypeError, ValueError):
                raise IdentifyError(fld, "value and tol must be numbers") from None
            weight = float(spec.pop("weight", 1.0))
            if not (tol > 0 and weight > 0 and math.isfinite(value)):
                raise IdentifyError(fld, f"tol and weight must be > 0 and value finite, got {value}, {tol}, {weight}")
        try:
            ms = M.parse_metric(name, spec, fld)
        except M.MetricError as e:
            raise IdentifyError(e.field, e.message) from None
        if required or has:
            target = Target(ms, value, tol, weight)
        out.append((ms, target))
    return out


def target_error(t: Target, m: float, settled: bool = True) -> float:
    """e_i: the distance to the target in tolerances (circular for a Δ13), MISSING_ERROR where not
    measurable, at least UNSETTLED_ERROR where the value did not settle, |e_i| capped at MISSING_ERROR."""
    if not math.isfinite(m):
        return MISSING_ERROR
    d = float(circ_diff(m, t.value)) if t.spec.kind in ANGLE_KINDS else m - t.value
    e = d / t.tol
    if not settled and abs(e) < UNSETTLED_ERROR:
        e = math.copysign(UNSETTLED_ERROR, e if e != 0 else 1.0)
    return max(-MISSING_ERROR, min(MISSING_ERROR, e))  # a wrong gait is no worse than an unmeasured one


def score(targets: list[Target], measured: dict[str, float], settled: dict[str, bool] | None = None) -> float:
    """The weighted distance D of quadruped.identify's docstring (``settled``: each metric's, default all)."""
    w = sum(t.weight for t in targets)
    st = settled or {}
    return math.sqrt(sum(t.weight * target_error(t, measured[t.spec.name], bool(st.get(t.spec.name, True))) ** 2
                         for t in targets) / w)

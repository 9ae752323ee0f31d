"""``kind = "sensitivity"``: SALib draws the parameter sets (Morris elementary effects by default,
Sobol as an option) over ``[sensitivity.parameters]``; every sample's evaluation forms one batch
(resumable, parallel); the analysis gives μ*, σ (or S1, ST) and a ranking per metric and per
target's distance |e| (sensitivity.parquet, samples.parquet, sensitivity.json)."""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from cosim.batch import Batch
from cosim.results import ResultStore, write_json, write_parquet

from .. import metrics as M
from .evaluations import (SETTLED, Evaluations, cached, evaluation_cost_s, evaluations_batch, metric_values,
                          plan_evaluations, search_study)
from .space import IdentifyError, Space, parse_space
from .targets import Target, parse_targets, target_error


@dataclass
class SensitivityPlan:
    method: str
    space: Space
    specs: list[M.MetricSpec]
    X: np.ndarray
    levels: int
    seed: int
    trajectories: int
    #: metrics declared with a target (value, tol): their distance |e| to it is analysed too
    targets: list[Target] = field(default_factory=list)


def sensitivity_plan(study) -> SensitivityPlan:
    t = study.data.get("sensitivity")
    if not isinstance(t, dict):
        raise IdentifyError("[sensitivity]", "a sensitivity study needs a [sensitivity] table")
    method = t.get("method", "morris")
    if method not in ("morris", "sobol"):
        raise IdentifyError("sensitivity.method", f"must be 'morris' or 'sobol', got {method!r}")
    space = parse_space(t.get("parameters"), "sensitivity.parameters", set(study.system.units))
    pairs = parse_targets(M.named_tables(t.get("metrics"), targets=True), "sensitivity.metrics", required=False)
    specs = [spec for spec, _ in pairs]
    targets = [tg for _, tg in pairs if tg is not None]
    r = int(t.get("trajectories", 6))
    levels = int(t.get("levels", 4))
    seed = int(t.get("seed", 1))
    if r < 2:
        raise IdentifyError("sensitivity.trajectories", f"must be >= 2, got {r}")
    if levels < 2 or levels % 2:
        raise IdentifyError("sensitivity.levels", f"must be an even number >= 2 (Morris), got {levels}")
    problem = space.salib_problem()
    if method == "morris":
        from SALib.sample import morris as ms
        X = ms.sample(problem, N=r, num_levels=levels, seed=seed)
    else:
        from SALib.sample import sobol as ss
        if any(c is not None for c in space.choices):
            raise IdentifyError("sensitivity.parameters", "Sobol indices need numeric parameters; use Morris for "
                                                          "categorical ones")
        X = ss.sample(problem, r, calc_second_order=False, seed=seed)
    return SensitivityPlan(method, space, specs, X, levels, seed, r, targets)


def sensitivity_param_sets(plan: SensitivityPlan) -> list[dict[str, Any]]:
    return [plan.space.decode(x) for x in plan.X]


def sensitivity_evaluations(study) -> Evaluations:
    """Every Morris/Sobol sample's evaluation (computed once per study)."""
    def make():
        plan = sensitivity_plan(study)
        return plan_evaluations(search_study(study, "sensitivity"), sensitivity_param_sets(plan), plan.specs)
    return cached(study, "evaluations", make)


def analyse_sensitivity(plan: SensitivityPlan, values: pd.DataFrame) -> pd.DataFrame:
    """μ*, σ (Morris; or S1, ST for Sobol) and the ranking per metric, and per target's distance |e|
    (10 where not measurable: a fall counts). Morris trajectories with an unmeasurable evaluation are
    left out of a metric's own row (their number is reported); Sobol needs every evaluation."""
    problem = plan.space.salib_problem()
    k = len(plan.space.names)
    rows = []
    outputs = []
    for spec in plan.specs:
        Y = values[spec.name].to_numpy(dtype=float)
        if spec.options.get("missing") is not None:  # censored: the declared stand-in
            Y = np.where(np.isfinite(Y), Y, spec.options["missing"])
        outputs.append((spec.name, Y))
    for t in plan.targets:  # the distance to the target in tolerances, |e| (10 when not measurable)
        st = values[t.spec.name + SETTLED] if t.spec.name + SETTLED in values else [True] * len(values)
        outputs.append((f"{t.spec.name} |e|", np.array([abs(target_error(t, m, bool(s)))
                                                        for m, s in zip(values[t.spec.name], st)])))
    names = plan.space.names
    for out, Y in outputs:
        if plan.method == "morris":
            from SALib.analyze import morris as ma
            traj = Y.reshape(-1, k + 1)
            keep = np.isfinite(traj).all(axis=1)
            if keep.sum() < 2:
                rows += [{"metric": out, "parameter": n, "mu_star": math.nan, "sigma": math.nan, "mu": math.nan,
                          "mu_star_conf": math.nan, "trajectories": int(keep.sum())} for n in names]
                continue
            Xk = plan.X.reshape(-1, k + 1, k)[keep].reshape(-1, k)
            res = ma.analyze(problem, Xk, traj[keep].ravel(), num_levels=plan.levels, seed=plan.seed)
            rows += [{"metric": out, "parameter": n, "mu_star": float(res["mu_star"][i]),
                      "sigma": float(res["sigma"][i]), "mu": float(res["mu"][i]),
                      "mu_star_conf": float(res["mu_star_conf"][i]), "trajectories": int(keep.sum())}
                     for i, n in enumerate(names)]
        else:
            from SALib.analyze import sobol as sa
            if not np.isfinite(Y).all():
                raise IdentifyError(f"sensitivity.metrics.{out}", f"Sobol indices need every evaluation: "
                                                                  f"{int((~np.isfinite(Y)).sum())} failed")
            res = sa.analyze(problem, Y, calc_second_order=False, seed=plan.seed)
            rows += [{"metric": out, "parameter": n, "S1": float(res["S1"][i]), "ST": float(res["ST"][i]),
                      "ST_conf": float(res["ST_conf"][i])} for i, n in enumerate(names)]
    df = pd.DataFrame(rows)
    key = "mu_star" if plan.method == "morris" else "ST"
    df["rank"] = df.groupby("metric")[key].rank(ascending=False, method="min")
    return df


def sensitivity_batch(study, about: dict) -> Batch:
    return evaluations_batch(study, sensitivity_evaluations(study), study.name, about)


def finish_sensitivity(study, out_dir: Path) -> pd.DataFrame:
    """The analysis of a completed (or partly completed) sensitivity batch: samples.parquet (each
    sample's parameters and metrics) and sensitivity.parquet (μ*, σ, rank per metric)."""
    plan = sensitivity_plan(study)
    values = metric_values(sensitivity_evaluations(study), ResultStore(out_dir), plan.specs,
                           study.analysis()["delta_13_reading"])
    k = len(plan.space.names)
    values.insert(1, "trajectory", [i // (k + 1) if plan.method == "morris" else i for i in range(len(values))])
    write_parquet(values, out_dir / "samples.parquet")
    table = analyse_sensitivity(plan, values)
    write_parquet(table, out_dir / "sensitivity.parquet")
    write_json({"search_body": study.data["sensitivity"].get("search_body", "exudyn"), "method": plan.method, "parameters": plan.space.names, "metrics": [s.name for s in plan.specs],
                "trajectories": plan.trajectories, "levels": plan.levels, "seed": plan.seed,
                "evaluations": len(values), "runs": len(sensitivity_evaluations(study).configs),
                "simulated_s_per_evaluation": evaluation_cost_s(plan.specs)}, out_dir / "sensitivity.json")
    return table

"""What the structure search showed (issue 23): from the folder of
``cosim run studies/identify/structure_screening.toml`` (Morris over the structural options and the
strongest parameters, under the settling protocols), the Markdown tables docs/calibration.md cites:

* the ranking: each factor's Morris μ* on the targets' distances |e| (quadruped.identify.targets:
  |e| in tolerances, 10 where not measurable, at least 3 where unsettled), summed over the targets;
* each structural option's effect on each target: for every choice, how many evaluations had it,
  how many stayed upright at f = 2, the median distance |e| per target and the best one;
* the best score per target over all evaluations, and the evaluations with the lowest D.

    python research/structure_search/analyse.py DIR

Prints Markdown on stdout. Nothing runs at import.
"""
from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np
import pandas as pd


def _targets():
    from quadruped import metrics as M
    from quadruped.identify.targets import parse_targets
    return [t for _, t in parse_targets(M.named_tables("paper", targets=True), "paper", required=True)]


def distances(samples: pd.DataFrame, targets) -> pd.DataFrame:
    """|e| per evaluation and target, and the weighted distance D (quadruped.identify.targets.score)."""
    from quadruped.identify.targets import score, target_error
    out = pd.DataFrame(index=samples.index)
    for t in targets:
        st = samples.get(t.spec.name + ":settled", pd.Series(True, index=samples.index))
        out[t.spec.name] = [abs(target_error(t, float(m), bool(s))) for m, s in zip(samples[t.spec.name], st)]
    out["D"] = [score(targets, {t.spec.name: float(r[t.spec.name]) for t in targets},
                      {t.spec.name: bool(r.get(t.spec.name + ":settled", True)) for t in targets})
                for _, r in samples.iterrows()]
    return out


def ranking(sens: pd.DataFrame) -> str:
    e = sens[sens["metric"].str.endswith(" |e|")].copy()
    e["target"] = e["metric"].str[:-4]
    tot = e.groupby("parameter")["mu_star"].sum().sort_values(ascending=False)
    lines = ["| rank | factor | Σ μ*(\\|e\\|) | strongest on |", "|---|---|---|---|"]
    for k, (p, v) in enumerate(tot.items(), 1):
        top = e[e["parameter"] == p].sort_values("mu_star", ascending=False).head(3)
        lines.append(f"| {k} | `{p}` | {v:.1f} | " + ", ".join(f"{r.target} {r.mu_star:.1f}" for r in top.itertuples())
                     + " |")
    return "\n".join(lines)


def option_effects(samples: pd.DataFrame, dist: pd.DataFrame, targets, options: list[str]) -> str:
    names = [t.spec.name for t in targets]
    head = "| option = choice | n | upright at f = 2 | median D | " + " | ".join(names) + " |"
    lines = [head, "|" + "---|" * (4 + len(names))]
    for o in options:
        for c in sorted(samples[o].dropna().unique(), key=str):
            m = samples[o] == c
            up = int(np.isfinite(samples.loc[m, "trot_f2"].astype(float)).sum())
            cells = [f"{dist.loc[m, n].median():.1f} ({dist.loc[m, n].min():.1f})" for n in names]
            lines.append(f"| `{o}` = {c} | {int(m.sum())} | {up} | {dist.loc[m, 'D'].median():.2f} | "
                         + " | ".join(cells) + " |")
    return "\n".join(lines)


def best_per_target(samples: pd.DataFrame, dist: pd.DataFrame, targets) -> str:
    lines = ["| target | paper | best \\|e\\| | its value | settled | evaluations within tolerance |",
             "|---|---|---|---|---|---|"]
    for t in targets:
        n = t.spec.name
        i = dist[n].idxmin()
        v = float(samples.loc[i, n])
        st = samples.loc[i, n + ":settled"] if n + ":settled" in samples else True
        hits = int((dist[n] <= 1.0).sum())
        lines.append(f"| {n} | {t.value:g} ± {t.tol:g} | {dist.loc[i, n]:.2f} | "
                     f"{'—' if not math.isfinite(v) else f'{v:.3f}'} | {bool(st)} | {hits} of {len(dist)} |")
    return "\n".join(lines)


def best_settings(samples: pd.DataFrame, dist: pd.DataFrame, params: list[str], k: int = 3) -> str:
    lines = ["| D | " + " | ".join(f"`{p}`" for p in params) + " |", "|" + "---|" * (1 + len(params))]
    for i in dist["D"].sort_values().index[:k]:
        vals = [samples.loc[i, p] for p in params]
        lines.append(f"| {dist.loc[i, 'D']:.2f} | " + " | ".join(f"{v:.4g}" if isinstance(v, float) else str(v)
                                                               for v in vals) + " |")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("folder", type=Path)
    a = ap.parse_args(argv)
    import json
    info = json.loads((a.folder / "sensitivity.json").read_text())
    samples = pd.read_parquet(a.folder / "samples.parquet")
    sens = pd.read_parquet(a.folder / "sensitivity.parquet")
    targets = _targets()
    dist = distances(samples, targets)
    params = list(info["parameters"])
    options = [p for p in params if not pd.api.types.is_numeric_dtype(samples[p])]
    print(f"## {a.folder.name}: {info['evaluations']} evaluations, {info['runs']} runs, "
          f"{info['trajectories']} trajectories, search body {info.get('search_body', 'exudyn')}\n")
    print("### Ranking\n\n" + ranking(sens) + "\n")
    print("### Each structural option's effect: median |e| (best |e|) per target\n\n"
          + option_effects(samples, dist, targets, options) + "\n")
    print("### The best per target\n\n" + best_per_target(samples, dist, targets) + "\n")
    print("### The lowest D\n\n" + best_settings(samples, dist, params) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

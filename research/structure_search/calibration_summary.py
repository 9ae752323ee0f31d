"""What the structure calibration has found so far (issue 23), from its trial ledger: the committed
``studies/identify/structure_calibrate.trials.json`` or any calibration folder's ``trials.json``
(quadruped.identify.ledger). The Markdown tables docs/calibration.md section 13 cites, regenerable
from what is in git, with no results folder:

* the run so far: trials complete, the two given starts' D, the best D and how many trials beat each
  start, the best-so-far D after every 25 trials;
* the best trial's targets: the measured value, settled or not, the note, the verdict;
* the best |e| per target over all trials and how many trials are within tolerance;
* the structural choices of the 10 best trials against all trials (does TPE leave the defaults?);
* each structural choice's effect on each target: over the trials with that choice, how many, the
  best D and the best |e| per target (TPE samples the choices unevenly, so a choice tried a few times
  shows what those few reached, not what the choice can reach).

The D here is the search body's (the twin's); the Exudyn re-score of the best trials is in the
folder's rescore-exudyn.parquet and the report, not in the ledger.

    python research/structure_search/calibration_summary.py LEDGER.json

Prints Markdown on stdout. Nothing runs at import.
"""
from __future__ import annotations

import argparse
import json
import math
from collections import Counter
from pathlib import Path


def _targets(calibrate: dict):
    """The calibration's own targets, from the [calibrate] table its ledger carries ("paper" or a table)."""
    from quadruped import metrics as M
    from quadruped.identify.targets import parse_targets
    return [t for _, t in parse_targets(M.named_tables(calibrate["targets"], targets=True), "calibrate.targets",
                                        required=True)]


def complete(trials: list[dict]) -> list[dict]:
    return [t for t in trials if t["state"] == "COMPLETE" and t["value"] is not None]


def error_of(target, trial: dict) -> float:
    """|e| of one trial on one target, from the metric and its settled flag the ledger recorded."""
    from quadruped.identify.targets import target_error
    a, n = trial["user_attrs"], target.spec.name
    return abs(target_error(target, float(a.get(f"metric.{n}", math.nan)), bool(a.get(f"settled.{n}", False))))


def options_of(done: list[dict]) -> list[str]:
    """The categorical parameters (the structural options) of the calibration's space."""
    return sorted(n for n, v in done[0]["params"].items() if isinstance(v, str))


def progress(trials: list[dict], every: int = 25) -> str:
    done = complete(trials)
    lines = [f"{len(done)} trials complete. The given starts: " +
             ", ".join(f"trial {t['number']} D = {t['value']:.3f}" for t in done[:2]) + "."]
    best = min(done, key=lambda t: (t["value"], t["number"]))
    lines.append(f"Best: trial {best['number']}, D = {best['value']:.3f}; " +
                 "; ".join(f"{sum(t['value'] < s['value'] for t in done)} of {len(done)} beat trial {s['number']}"
                           for s in done[:2]) + ".")
    marks, low = [], math.inf
    for k, t in enumerate(done, 1):
        low = min(low, t["value"])
        if k % every == 0 or k == len(done):
            marks.append(f"{k}: {low:.3f}")
    lines.append("Best D so far after N trials: " + ", ".join(marks) + ".")
    return "\n".join(lines)


def best_trial_table(trials: list[dict], targets) -> str:
    best = min(complete(trials), key=lambda t: (t["value"], t["number"]))
    a = best["user_attrs"]
    lines = [f"Trial {best['number']} (D = {best['value']:.3f} on the search body):", "",
             "| target | paper | measured | settled | \\|e\\| | note |", "|---|---|---|---|---|---|"]
    for t in targets:
        n = t.spec.name
        m, s = float(a.get(f"metric.{n}", math.nan)), bool(a.get(f"settled.{n}", False))
        e = error_of(t, best)
        lines.append(f"| {n} | {t.value:g} ± {t.tol:g} | {'—' if not math.isfinite(m) else f'{m:.3f}'} | "
                     f"{'yes' if s else 'no'} | {e:.2f} | {a.get(f'note.{n}', '')} |")
    return "\n".join(lines)


def best_per_target(trials: list[dict], targets) -> str:
    done = complete(trials)
    lines = ["| target | paper | best \\|e\\| | its value | settled | trial | trials within tolerance |",
             "|---|---|---|---|---|---|---|"]
    for t in targets:
        n = t.spec.name
        errs = [(error_of(t, r), r["number"], r) for r in done]
        e, num, r = min(errs, key=lambda x: (x[0], x[1]))
        m = float(r["user_attrs"].get(f"metric.{n}", math.nan))
        lines.append(f"| {n} | {t.value:g} ± {t.tol:g} | {e:.2f} | {'—' if not math.isfinite(m) else f'{m:.3f}'} | "
                     f"{'yes' if r['user_attrs'].get(f'settled.{n}') else 'no'} | {num} | "
                     f"{sum(x[0] <= 1.0 for x in errs)} of {len(done)} |")
    return "\n".join(lines)


def structure_of_the_best(trials: list[dict], k: int = 10) -> str:
    done = complete(trials)
    options = options_of(done)
    if not options:
        return f"(no categorical parameters among {', '.join(sorted(done[0]['params']))})"
    top = sorted(done, key=lambda t: (t["value"], t["number"]))[:k]
    lines = [f"| option | choices in the {len(top)} best | in all {len(done)} |", "|---|---|---|"]
    for o in options:
        fmt = lambda c: ", ".join(f"{v} {n}" for v, n in sorted(c.items(), key=lambda x: (-x[1], x[0])))
        lines.append(f"| `{o}` | {fmt(Counter(t['params'][o] for t in top))} | "
                     f"{fmt(Counter(t['params'][o] for t in done))} |")
    return "\n".join(lines)


def choice_effects(trials: list[dict], targets) -> str:
    done = complete(trials)
    options = options_of(done)
    if not options:
        return "(no categorical parameters)"
    names = [t.spec.name for t in targets]
    lines = ["| option = choice | trials | best D | " + " | ".join(names) + " |",
             "|---|---|---|" + "---|" * len(names)]
    for o in options:
        for choice in sorted({t["params"][o] for t in done}):
            rows = [t for t in done if t["params"][o] == choice]
            best = [min(error_of(t, r) for r in rows) for t in targets]
            lines.append(f"| `{o}` = {choice} | {len(rows)} | {min(r['value'] for r in rows):.3f} | "
                         + " | ".join(f"{e:.2f}" for e in best) + " |")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("ledger", type=Path, help="a calibration's trials.json")
    a = ap.parse_args(argv)
    doc = json.loads(a.ledger.read_text(encoding="utf-8"))
    trials, targets = doc["trials"], _targets(doc["identity"]["calibrate"])
    print(f"## {doc['identity'].get('study', a.ledger.stem)}\n")
    print(progress(trials) + "\n")
    print("### The best trial\n\n" + best_trial_table(trials, targets) + "\n")
    print("### The best per target\n\n" + best_per_target(trials, targets) + "\n")
    print("### The structure of the best trials\n\n" + structure_of_the_best(trials) + "\n")
    print("### Each structural choice's effect on each target (best |e| over its trials)\n\n"
          + choice_effects(trials, targets) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Run the same closed-loop study with each built-in controller and compare their gaits.

    python research/compare_controllers.py OUTDIR [--duration 8] [--f 2.0 3.2] [--delta0 2.2] [--figures DIR]

For every controller x waist-stiffness parameter f (Eq. 8) this builds the FMU into
OUTDIR/fmus, writes a study file OUTDIR/studies/<controller>-f<f>.toml that names it
by path (the one-line swap of issue 8), runs it with quadruped.runs.run_study, and
writes OUTDIR/summary.csv, OUTDIR/summary.md (the table in docs/controllers.md) and
the figures OUTDIR/delta13.png and OUTDIR/landing_phase.png (copied, with summary.md,
to --figures DIR, e.g. docs/figures, when given). Six 8 s runs take about 80 s.

It shows the three cases of Aoi et al. (2011) Sec. II D: PyOpenLoopGait (neither Eq. 6
nor Eq. 7) keeps the initial Delta_13; KuramotoCPG (Eq. 6 over all pairs, no Eq. 7)
pulls Delta_13 to the coupling's Delta*_13 whatever f is; PhaseResetCPG (Eq. 6 within
girdles plus Eq. 7) lets the body set Delta_13, so it depends on f.
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import pandas as pd

from quadruped.analysis import circ_diff, circ_mean

TWO_PI = 2 * math.pi
CONTROLLERS = ("PhaseResetCPG", "KuramotoCPG", "PyOpenLoopGait")
#: Delta*_13 of KuramotoCPG's gait presets (variables.GAIT_PSI): walk, trot, pace
KURAMOTO_DELTA13 = {1: math.pi / 2, 2: math.pi, 3: 0.0}

STUDY = """# written by compare_controllers
[study]
name = "{name}"
kind = "single"
duration_s = {duration}

[controller]
fmu = "{fmu}"

[controller.parameters]
T_sw = 0.1
T_st = 0.3
D = 0.056
ramp_time = {ramp_time}
{extra}
[body.parameters]
f = {f}

[initial]
delta_13 = {delta0}

[record]
every_steps = 100
"""


def study_toml(fmu: Path | str, f: float, delta0: float, duration: float = 6.0, ramp_time: float = 1.0,
               extra: dict | None = None, name: str = "compare") -> str:
    """A single-run study with T_sw = 0.1 s, T_st = 0.3 s, D = 5.6 cm, body f [-] and initial Delta_13 [rad]."""
    ex = "".join(f"{k} = {v!r}\n" for k, v in (extra or {}).items())
    return STUDY.format(name=name, duration=float(duration), fmu=Path(fmu).as_posix(), ramp_time=float(ramp_time),
                        extra=ex, f=float(f), delta0=float(delta0))


def summarize(events: pd.DataFrame, runs: pd.DataFrame, last_s: float = 2.0) -> dict:
    """Delta_13 at limb-1 landings: first value, circular mean and spread over the last *last_s* seconds."""
    row = runs.iloc[0]
    out = {"status": row["status"], "reason": row["reason"], "distance_m": float(row["distance_m"]),
           "mean_speed_m_s": float(row["mean_speed_m_s"]), "landings": int(len(events))}
    if len(events) == 0:
        return out | {"delta13_first": math.nan, "delta13_end": math.nan, "delta13_spread": math.nan}
    ev = events[events["limb"] == 1]
    t_end = float(row["sim_time_s"])
    tail = ev[ev["t"] >= t_end - last_s]
    end = circ_mean(tail["delta_13"]) if len(tail) else math.nan  # phase differences wrap (Eq. 5)
    spread = max((abs(float(circ_diff(x, end))) for x in tail["delta_13"]), default=math.nan)
    return out | {"delta13_first": float(ev["delta_13"].iloc[0]) if len(ev) else math.nan,
                  "delta13_end": end, "delta13_spread": spread}


def run_one(out: Path, controller: str, fmu: Path, f: float, delta0: float, duration: float,
            extra: dict | None = None):
    """Write and run one study; return (events, runs) frames."""
    from quadruped.runs import run_study
    from quadruped.study import load_study
    tag = f"{controller}-f{f:g}"
    sdir = out / "studies"
    sdir.mkdir(parents=True, exist_ok=True)
    p = sdir / f"{tag}.toml"
    p.write_text(study_toml(fmu, f, delta0, duration, extra=extra, name=tag))
    store = run_study(load_study(p), out / "runs" / tag, progress=False)
    return store.read("events"), store.read("runs")


def figures(out: Path, results: dict, delta0: float) -> list[Path]:
    """delta13.png: Delta_13 at limb-1 landings vs time, one panel per controller, one line per f;
    landing_phase.png: phase of the landing limb at touchdown."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    ctrls = list(dict.fromkeys(c for c, _ in results))
    fs = sorted(dict.fromkeys(f for _, f in results))
    paths = []
    for fname, col, ylabel in (("delta13.png", "delta_13", r"$\Delta_{13}$ at limb-1 landings [rad]"),
                               ("landing_phase.png", "phi_land", "landing phase of limb 1 [rad]")):
        fig, axes = plt.subplots(1, len(ctrls), figsize=(4 * len(ctrls), 3.2), sharey=True, squeeze=False)
        for ax, c in zip(axes[0], ctrls):
            for f in fs:
                ev = results.get((c, f), (pd.DataFrame(), None))[0]
                if len(ev):
                    e = ev[ev["limb"] == 1]
                    ax.plot(e["t"], e[col], "o-", ms=3, label=f"f = {f:g}")
            if col == "delta_13":
                ax.axhline(delta0, color="0.6", ls=":", lw=1, label="initial")
                if c == "KuramotoCPG":
                    ax.axhline(KURAMOTO_DELTA13[1], color="k", ls="--", lw=1, label=r"$\Delta^*_{13}$ (walk)")
            ax.set_title(c)
            ax.set_xlabel("t [s]")
            ax.set_ylim(0, TWO_PI)
            ax.grid(alpha=0.3)
        axes[0][0].set_ylabel(ylabel)
        axes[0][-1].legend(fontsize=7, loc="upper right")
        fig.tight_layout()
        p = out / fname
        fig.savefig(p, dpi=90)
        plt.close(fig)
        paths.append(p)
    return paths


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python research/compare_controllers.py", description=__doc__.split("\n\n")[0])
    ap.add_argument("out", type=Path, help="output folder")
    ap.add_argument("--duration", type=float, default=8.0, help="simulated time per run [s]")
    ap.add_argument("--f", type=float, nargs="+", default=[2.0, 3.2], help="waist stiffness parameters f [-]")
    ap.add_argument("--delta0", type=float, default=2.2, help="initial Delta_13 [rad]")
    ap.add_argument("--controllers", nargs="+", default=list(CONTROLLERS), choices=CONTROLLERS)
    ap.add_argument("--figures", type=Path, help="also copy the PNGs and summary.md here (e.g. docs/figures)")
    a = ap.parse_args(argv)
    from controllers.build import build_builtin
    out: Path = a.out
    out.mkdir(parents=True, exist_ok=True)
    results, rows = {}, []
    for c in a.controllers:
        fmu = build_builtin(c, out / "fmus")
        for f in a.f:
            ev, runs = run_one(out, c, fmu, f, a.delta0, a.duration)
            results[(c, f)] = (ev, runs)
            s = summarize(ev, runs)
            rows.append({"controller": c, "f": f, "delta13_initial": a.delta0} | s)
            print(f"{c:15s} f={f:<4g} {s['status']:7s} Delta13 end {s['delta13_end']:.3f} rad "
                  f"(spread {s['delta13_spread']:.3f}), {s['distance_m']:.3f} m", file=sys.stderr)
    df = pd.DataFrame(rows)
    df.to_csv(out / "summary.csv", index=False)
    md = ["| controller | f | status | Δ13 initial [rad] | Δ13 first landing [rad] | Δ13 last 2 s [rad] "
          "| spread [rad] | distance [m] | speed [m/s] |", "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        md.append(f"| {r['controller']} | {r['f']:g} | {r['status']} | {r['delta13_initial']:.2f} | "
                  f"{r['delta13_first']:.2f} | {r['delta13_end']:.2f} | {r['delta13_spread']:.2f} | "
                  f"{r['distance_m']:.2f} | {r['mean_speed_m_s']:.3f} |")
    (out / "summary.md").write_text("\n".join(md) + "\n")
    made = figures(out, results, a.delta0) + [out / "summary.md"]
    if a.figures:
        import shutil
        a.figures.mkdir(parents=True, exist_ok=True)
        made = [Path(shutil.copy2(p, a.figures / p.name)) for p in made]
    for p in made:
        print(p)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""The `cosim` command line. Bad input exits non-zero with one clear message, never a traceback."""
from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

EXIT_USAGE = 2


class CliError(Exception):
    pass


def _out_dir(study_path: Path, out: str | None, quick: bool) -> Path:
    if out:
        return Path(out)
    return Path("results") / (study_path.stem + ("-quick" if quick else ""))


def cmd_run(a) -> int:
    from .execution import run_study
    from .study import load_study
    study = load_study(a.study, quick=a.quick)
    _validate(study)
    out = _out_dir(Path(a.study), a.out, a.quick)
    if a.workers is not None and a.workers < 1:
        raise CliError(f"--workers must be >= 1, got {a.workers}")
    store = run_study(study, out, progress=not a.no_progress, serial=a.serial, workers=a.workers,
                      scheduler=a.scheduler, timeout_s=a.timeout)
    runs = store.read("runs")
    n_fail = int((runs["status"] != "ok").sum()) if len(runs) else 0
    print(f"{len(runs)} run(s) in {out}: {len(runs) - n_fail} ok, {n_fail} failed")
    if a.report:
        from .report import write_report
        print(f"report: {write_report(out)}")
    return 0


def _validate(study) -> list[str]:
    """Everything short of running: FMU present and loadable, connections, parameters, initialisation."""
    from .contract import check_fmu
    from .runner import build_system, ensure_fmu
    from .master import Master
    from .system import ValidationError
    fmu = ensure_fmu(study)
    h = study.runs()[0].config["step_size_s"]
    report = check_fmu(fmu, "quadruped-controller", step_size_s=h)
    if not report.ok:
        raise ValidationError([f"controller FMU {fmu} (controller.fmu): {r.item}: expected {r.expected}, "
                               f"found {r.found}" for r in report.problems], str(study.path))
    lines = []
    for spec in study.runs():
        system = build_system(spec.config, fmu, source=str(study.path))
        m = Master(system, spec.config["step_size_s"], spec.config["scheme"])
        try:
            m.initialize()
        finally:
            m.terminate()
        lines.append(spec.run_id)
    return lines


def cmd_validate(a) -> int:
    from .study import load_study
    study = load_study(a.study, quick=a.quick)
    ids = _validate(study)
    print(f"{a.study}: valid ({study.kind}, {len(ids)} run(s), controller {study.fmu_path()})")
    return 0


def cmd_inspect(a) -> int:
    from .fmu_unit import read_fmu_description, variables_from_description
    if a.contract:  # conformance table; exit 0 only when the FMU conforms
        from .contract import check_fmu
        rep = check_fmu(a.fmu, a.contract)
        print(rep.table())
        return 0 if rep.ok else 1
    md = read_fmu_description(a.fmu)
    vs = variables_from_description(md)
    print(f"{a.fmu}: FMI {md.fmiVersion}, model '{md.modelName}', GUID {md.guid}")
    print(f"  co-simulation: {'yes' if md.coSimulation else 'no'}; model exchange: "
          f"{'yes' if md.modelExchange else 'no'}")
    w = max((len(n) for n in vs), default=4)
    print(f"  {'name':<{w}}  {'type':<7} {'causality':<19} {'variability':<11} {'unit':<8} start")
    for v in sorted(vs.values(), key=lambda v: (v.causality.value, v.name)):
        print(f"  {v.name:<{w}}  {v.type.value:<7} {v.causality.value:<19} {v.variability.value:<11} "
              f"{v.unit:<8} {'' if v.start is None else v.start}")
    return 0


def cmd_fmu_build(a) -> int:
    from cpg_component.build import BUILTINS, build_builtin
    from .paths import fmus_dir
    out = Path(a.out) if a.out else fmus_dir()
    names = list(BUILTINS) if a.all else [a.name]
    for name in names:
        if name not in BUILTINS:
            raise CliError(f"fmu build --name: unknown built-in controller {name!r}; built-ins: "
                           f"{', '.join(BUILTINS)}")
    for name in names:
        print(build_builtin(name, out))
    return 0


def cmd_status(a) -> int:
    import json
    from .results import ResultStore
    d = Path(a.dir)
    man = d / "manifest.json"
    if not man.is_file():
        raise CliError(f"{d}: no manifest.json (not a cosim output folder)")
    runs = json.loads(man.read_text())["runs"]
    store = ResultStore(d)
    rows = store.read("runs")
    status = dict(zip(rows["run_id"], rows["status"])) if len(rows) else {}
    reason = dict(zip(rows["run_id"], rows["reason"])) if len(rows) else {}
    n_ok = sum(1 for r in runs if status.get(r["run_id"]) == "ok")
    n_fail = sum(1 for r in runs if r["run_id"] in status and status[r["run_id"]] != "ok")
    print(f"{d}: {len(runs)} runs: {n_ok} done, {n_fail} failed, {len(runs) - n_ok - n_fail} pending")
    for r in runs:
        s = status.get(r["run_id"], "pending")
        extra = f"  {reason[r['run_id']]}" if s == "failed" else ""
        print(f"  {r['index']:4d} {r['run_id']} {s}{extra}")
    return 0


def cmd_report(a) -> int:
    from .report import write_report
    print(write_report(a.dir, a.output))
    return 0


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="cosim", description="Co-simulation of the Aoi et al. (2011) quadruped: "
                                "Exudyn body + controller FMU, studies, reports.")
    sub = p.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run", help="run a study file", description="Run a study; completed runs in the output "
                       "folder are kept and not recomputed.")
    r.add_argument("study", help="study TOML file")
    r.add_argument("--out", help="output folder (default results/<study>)")
    r.add_argument("--quick", action="store_true", help="use the study's [quick] variant")
    r.add_argument("--report", action="store_true", help="write report.html when done")
    r.add_argument("--no-progress", action="store_true", help="no progress output")
    g = r.add_mutually_exclusive_group()
    g.add_argument("--workers", type=int, help="worker processes of the embedded Dask LocalCluster "
                   "(default: one per core)")
    g.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="run on an existing Dask cluster")
    g.add_argument("--serial", action="store_true", help="run in this process, one run after another")
    r.add_argument("--timeout", type=float, metavar="SECONDS", help="fail a run after this much wall time")
    r.set_defaults(fn=cmd_run)
    st = sub.add_parser("status", help="done, failed and pending runs of an output folder",
                        description="Compare an output folder with its manifest: which runs are done, failed "
                                    "or still pending.")
    st.add_argument("dir")
    st.set_defaults(fn=cmd_status)
    v = sub.add_parser("validate", help="check a study without running it",
                       description="Parse the study, build/load the controller FMU, check every connection "
                                   "and parameter, and initialise the units once.")
    v.add_argument("study")
    v.add_argument("--quick", action="store_true", help="check the [quick] variant")
    v.set_defaults(fn=cmd_validate)
    i = sub.add_parser("inspect", help="list an FMU's variables", description="Show an FMU's interface, or "
                       "with --contract check it against a contract (exit 0 only when it conforms, 1 if not).")
    i.add_argument("fmu")
    i.add_argument("--contract", choices=["quadruped-controller"],
                   help="check conformance to this contract (docs/controller-contract.md) and print a table")
    i.set_defaults(fn=cmd_inspect)
    f = sub.add_parser("fmu", help="FMU tools", description="Build the built-in controller FMUs.")
    fs = f.add_subparsers(dest="fmu_cmd", required=True)
    b = fs.add_parser("build", help="build a built-in controller FMU (PhaseResetCPG, KuramotoCPG, PyOpenLoopGait)",
                      description="C controllers: generate modelDescription.xml and the value-reference table, "
                                  "compile with strict warnings and write fmus/<name>.fmu (sources included). "
                                  "PyOpenLoopGait: package cpg_component/py_open_loop_gait.py with pythonfmu.")
    b.add_argument("--name", default="PhaseResetCPG",
                   help="built-in to build: PhaseResetCPG (default), KuramotoCPG or PyOpenLoopGait")
    b.add_argument("--all", action="store_true", help="build every built-in controller")
    b.add_argument("--out", help="output folder (default fmus/)")
    b.set_defaults(fn=cmd_fmu_build)
    rp = sub.add_parser("report", help="write an HTML report of an output folder",
                        description="Write a self-contained HTML report (figures and tables).")
    rp.add_argument("dir")
    rp.add_argument("--output", help="HTML path (default DIR/report.html)")
    rp.set_defaults(fn=cmd_report)
    return p


def main(argv: list[str] | None = None) -> int:
    from .fmu_unit import FmuLoadError
    from .study import StudyError
    from .system import ValidationError
    from .unit import UnitError
    args = parser().parse_args(argv)
    try:
        return args.fn(args)
    except (StudyError, ValidationError, UnitError, FmuLoadError, FileNotFoundError, CliError) as e:
        print(f"cosim: error: {e}", file=sys.stderr)
        return EXIT_USAGE
    except BrokenPipeError:  # e.g. `cosim inspect X | head`
        sys.stderr.close()
        return 0
    except KeyboardInterrupt:
        print("cosim: interrupted; completed runs are saved, rerun the same command to resume", file=sys.stderr)
        return 130
    except Exception as e:  # a bug, not bad input: still one line, unless asked for the traceback
        if os.environ.get("COSIM_DEBUG"):
            raise
        print(f"cosim: internal error: {type(e).__name__}: {e} (set COSIM_DEBUG=1 for the traceback)",
              file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())

"""The `cosim` command line. Bad input exits non-zero with one clear message, never a traceback.

Exit codes (README): 0 success (every run ok); 1 internal error (a bug: please report it);
2 bad input or refused (a study, FMU, option or output folder, named in the message);
3 the study completed but some runs failed (their reasons are in runs.parquet and `cosim status`);
4 an FMU does not conform to the contract (`cosim inspect FMU --contract quadruped-controller`);
130 interrupted.
"""
from __future__ import annotations

import argparse
import os
import re
import sys
from pathlib import Path

from cosim.errors import CosimError

EXIT_OK, EXIT_INTERNAL, EXIT_USAGE, EXIT_RUNS_FAILED, EXIT_NONCONFORMING, EXIT_INTERRUPTED = 0, 1, 2, 3, 4, 130


class CliError(CosimError):
    """Bad use of the command line (an option, a combination of options)."""


def _out_dir(study_path: Path, out: str | None, quick: bool, overrides: dict | None = None) -> Path:
    """--out, else results/<study>[-quick]; a study with command-line overrides gets a folder of its own
    (results/<study>[-quick]-set-<hash of the overrides>), never the folder of the file's values."""
    if out:
        return Path(out)
    name = study_path.stem + ("-quick" if quick else "")
    if overrides:
        from cosim.identity import digest
        name += f"-set-{digest(overrides, 8)}"
    return Path("results") / name


def _overrides(a, cmd: str) -> list:
    """The command line's --set, --duration and --step-size (quadruped.study.overrides)."""
    from .study.overrides import from_options
    try:
        return from_options(a.set, a.duration, a.step_size)
    except ValueError as e:
        raise CliError(f"{cmd}: {e}") from None


def _load(a, cmd: str):
    from .ssp import is_ssp_file
    from .study import load_study
    overrides = _overrides(a, cmd)
    if overrides and is_ssp_file(a.study):
        raise CliError(f"{cmd} {a.study}: an SSP file's values are its own; --set, --duration and --step-size "
                       f"apply to study files")
    return load_study(a.study, quick=a.quick, allow_long=a.allow_long, overrides=overrides)


def cmd_run(a) -> int:
    from cosim.batch import check_options
    from .runs import prestart, print_warnings, run_study_outcome, validate
    from .ssp import is_ssp_file
    check_options(a.workers, a.scheduler, a.timeout)
    if is_ssp_file(a.study) and not _overrides(a, "run"):
        return _run_ssp(a)
    study = _load(a, "run")
    print_warnings(study)
    out = _out_dir(Path(a.study), a.out, a.quick, study.overrides)
    if study.overrides:
        print(f"cosim: overrides: {', '.join(f'{k}={v}' for k, v in study.overrides.items())} (into {out})",
              file=sys.stderr)
    local = 1 if (a.serial or a.scheduler or a.dask) else min(a.workers or os.cpu_count() or 1, len(study.runs()))
    prestart(study, local)  # the run processes import while the study is validated and planned
    validate(study)
    if study.kind == "calibrate":
        return _calibrate(study, out, a)
    res = run_study_outcome(study, out, progress=not a.no_progress, serial=a.serial, workers=a.workers,
                            scheduler=a.scheduler, timeout_s=a.timeout, force=a.force,
                            retry_failed=a.retry_failed, dask=a.dask)
    print(f"{res.total} run(s) in {out}: {res.ok} ok, {res.failed} failed"
          + (f", {res.total - res.ok - res.failed} not complete" if res.ok + res.failed < res.total else ""))
    for rid, why in list(res.reasons.items())[:5]:
        print(f"  failed {rid}: {why[:160]}")
    if a.report:
        from .report import write_report_verdict
        path, said = write_report_verdict(out)
        print(f"report: {path}" + (f"\n{said}" if said else ""))
    return EXIT_OK if res.ok == res.total else EXIT_RUNS_FAILED


def _ssp_batch_checked(a, cmd: str):
    """An SSP file's batch of one run, checked as `cosim run` checks it before running: the archive,
    the SSD against the SSP 1.0 schema, components, connectors, connections and parameters
    (quadruped.ssp), then the units built, connected and initialised in a child process."""
    from cosim.system import ValidationError
    from .runs import check_setups_isolated
    from .ssp import SspError, ssp_batch
    if a.quick:
        raise CliError(f"{cmd} {a.study}: an SSP file has no quick variant")
    try:
        batch = ssp_batch(Path(a.study))
    except SspError as e:
        raise CliError(str(e)) from None
    problems = check_setups_isolated([r.config for r in batch.runs], a.study)
    if problems:
        raise ValidationError(problems, a.study)
    return batch


def _run_ssp(a) -> int:
    """An SSP file as a single study: its one run, into --out (default results/<file stem>)."""
    out = Path(a.out) if a.out else Path("results") / Path(a.study).stem
    batch = _ssp_batch_checked(a, "run")
    from cosim.batch import run_batch
    res = run_batch(batch, out, progress=not a.no_progress, serial=True, scheduler=a.scheduler,
                    timeout_s=a.timeout, force=a.force, retry_failed=a.retry_failed, dask=a.dask)
    print(f"{res.total} run(s) in {out}: {res.ok} ok, {res.failed} failed")
    for rid, why in list(res.reasons.items())[:5]:
        print(f"  failed {rid}: {why[:160]}")
    if a.report:
        from .report import write_report_verdict
        path, said = write_report_verdict(out)
        print(f"report: {path}" + (f"\n{said}" if said else ""))
    return EXIT_OK if res.ok == res.total else EXIT_RUNS_FAILED


def _calibrate(study, out: Path, a) -> int:
    from .identify import best_trial, calibration_plan, run_calibration
    table = run_calibration(study, out, progress=not a.no_progress, serial=a.serial, workers=a.workers,
                            scheduler=a.scheduler, timeout_s=a.timeout, force=a.force, retry_failed=a.retry_failed,
                            dask=a.dask)
    best = best_trial(table)
    plan = calibration_plan(study)
    print(f"{len(table)} trial(s) in {out}: best trial {int(best['trial'])}, score D = {best['score']:.3f}; "
          f"its parameters in {out / 'best.toml'}")
    for t in plan.targets:
        print(f"  {t.spec.name}: wanted {t.value:g} ± {t.tol:g}, measured {best.get('metric.' + t.spec.name)}")
    if a.report:
        from .report import write_report
        print(f"report: {write_report(out)}")
    return EXIT_OK


def cmd_validate(a) -> int:
    from .runs import print_warnings, validate
    from .ssp import is_ssp_file
    if is_ssp_file(a.study) and not _overrides(a, "validate"):
        (r,) = _ssp_batch_checked(a, "validate").runs
        c = r.config
        units = ", ".join(f"{u.name} {Path(u.fmu).name}" for u in c.units)
        print(f"{a.study}: valid (SSP 1.0, 1 run: {c.steps} steps of {c.step_size_s:g} s, {c.scheme}; {units})")
        return EXIT_OK
    study = _load(a, "validate")
    print_warnings(study)
    ids = validate(study)
    units = ", ".join(f"{n} {u.fmu_path or u.type}" for n, u in study.system.units.items())
    print(f"{a.study}: valid ({study.kind}, {len(ids)} run(s); {units})")
    return EXIT_OK


def cmd_inspect(a) -> int:
    from cosim.fmu_unit import read_fmu_description, variables_from_description
    from .ssp import is_ssp_file
    if is_ssp_file(a.fmu):
        if a.contract or a.behaviour:
            raise CliError(f"inspect --contract/--behaviour: {a.fmu} is an SSP file; give the controller's FMU "
                           f"(`cosim inspect {a.fmu}` lists its components)")
        return _inspect_ssp(a.fmu)
    if a.behaviour and not a.contract:
        raise CliError("inspect --behaviour: give --contract quadruped-controller too")
    if a.contract:  # conformance table; exit 0 only when the FMU conforms
        from .contract import check_fmu
        rep = check_fmu(a.fmu, a.contract, behaviour=a.behaviour)
        print(rep.table())
        return EXIT_OK if rep.ok else EXIT_NONCONFORMING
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


def _inspect_ssp(path: str) -> int:
    from .ssp import SspError, inspect_ssp
    try:
        s = inspect_ssp(Path(path))
    except SspError as e:
        raise CliError(str(e)) from None
    span = (f"{s.start_s:g}..{s.stop_s:g} s" if s.start_s is not None and s.stop_s is not None
            else "no start/stop time")
    step = f"base step {s.step_size_s:g} s (OSP annotation)" if s.step_size_s else "no step size (no OSP annotation)"
    print(f"{path}: SSP 1.0, system '{s.system}'" + (f" ({s.generation_tool})" if s.generation_tool else ""))
    print(f"  default experiment: {span}, {step}; annotations: {', '.join(s.annotations) or 'none'}")
    print(f"  components ({len(s.components)}):")
    w = max((len(c.name) for c in s.components), default=4)
    for c in s.components:
        print(f"    {c.name:<{w}}  {c.source}  FMI {c.fmi_version} model '{c.model_name}'  {c.size_bytes} bytes  "
              f"sha256 {c.sha256}")
    print(f"  connections ({len(s.connections)}):")
    for src, dst in s.connections:
        print(f"    {src} -> {dst}")
    print(f"  parameter sets ({len(s.parameter_sets)}):")
    for ps in s.parameter_sets:
        print(f"    {ps.component}: '{ps.name}' ({ps.source}), {len(ps.values)} value(s)")
        for name, typ, value, unit in ps.values:
            print(f"      {name} = {value} ({typ}{', ' + unit if unit else ''})")
    return EXIT_OK


def cmd_fmu_build(a) -> int:
    from controllers.build import build_python_fmu
    from .builtins import NAMES, build
    from .paths import fmus_dir
    out = Path(a.out) if a.out else fmus_dir()
    if a.c:
        if a.all or a.pythonfmu:
            raise CliError("fmu build: give --c FOLDER alone (not with --all or --pythonfmu)")
        from controllers.build import build_c_fmu
        try:
            print(build_c_fmu(a.c, out, a.name))
        except (FileNotFoundError, ValueError, SyntaxError, RuntimeError) as e:
            raise CliError(f"fmu build --c {a.c}: {e}") from None
        return EXIT_OK
    if a.pythonfmu:
        if a.all:
            raise CliError("fmu build: give --pythonfmu SCRIPT or --all, not both")
        try:
            print(build_python_fmu(out, a.name, script=a.pythonfmu))
        except (FileNotFoundError, ValueError, SyntaxError) as e:
            raise CliError(f"fmu build --pythonfmu {a.pythonfmu}: {e}") from None
        return EXIT_OK
    names = list(NAMES) if a.all else [a.name or "PhaseResetCPG"]
    for name in names:
        if name not in NAMES:
            from cosim.suggest import did_you_mean
            raise CliError(f"fmu build --name: unknown built-in {name!r}{did_you_mean(name, NAMES)}; built-ins: "
                           f"{', '.join(NAMES)}")
    from .pythonfmu_shim import ShimError
    for name in names:
        try:
            print(build(name, out))
        except ShimError as e:  # no gcc or no Python headers for the body FMU's binary
            raise CliError(f"fmu build --name {name}: {e}") from None
    return EXIT_OK


def cmd_export_ssp(a) -> int:
    from .ssp import SspError, export_ssp
    from .study import load_study
    study = load_study(a.study, quick=a.quick, allow_long=a.allow_long)
    runs = study.runs()
    if not 0 <= a.run < len(runs):
        raise CliError(f"export-ssp --run {a.run}: {a.study} has runs 0..{len(runs) - 1}")
    from cosim.batch import plan_runs
    (planned,) = plan_runs([runs[a.run]])
    try:
        path = export_ssp(planned.config, Path(a.output), study.data["study"].get("description", ""))
    except SspError as e:
        raise CliError(f"export-ssp: {e}") from None
    if planned.config.scheme != "jacobi":  # docs/interop.md: libcosim and Ecos step every unit Jacobi-style
        print(f"cosim: note: {path} steps {planned.config.scheme} in `cosim run`; libcosim and Ecos step Jacobi "
              f"(every unit from the outputs of t_n), so their runs differ from ours by the 0.1 ms delay; set "
              f"scheme = \"jacobi\" in the study for the same numbers in every engine (docs/interop.md)",
              file=sys.stderr)
    print(path)
    return EXIT_OK


def cmd_status(a) -> int:
    from .runs import status
    d = Path(a.dir)
    if (d / "calibration.json").is_file():
        return _calibration_status(d)
    if not (d / "manifest.json").exists():
        from .folders import studies_status
        rows = studies_status(d)
        if rows:
            return _studies_status(d, rows)
    st = status(d)
    runs = st["manifest"]["runs"]
    status = st["status"]
    count = {k: sum(1 for s, _ in status.values() if s == k) for k in ("ok", "failed", "pending", "incomplete")}
    print(f"{d}: study '{st['manifest']['study']}', {len(runs)} runs: {count['ok']} done, {count['failed']} "
          f"failed, {count['pending'] + count['incomplete']} pending"
          + (f" ({count['incomplete']} incomplete)" if count["incomplete"] else ""))
    if st["holder"]:
        print(f"  in use: {st['holder']}")
    if st["stale"]:
        print("  STALE: the current code and FMU would give other runs than these results:")
        for line in st["stale"]:
            print(f"    - {line}")
        print("  rerunning refuses to mix them: use --out NEW, or --force to set these results aside")
    for r in runs:
        s, why = status[r["run_id"]]
        if r["run_id"] in st["running"]:
            info = st["running"][r["run_id"]]
            s, why = "running", f"pid {info.get('pid')} on {info.get('host')}"
        label = {"ok": "done"}.get(s, s)
        print(f"  {r['index']:4d} {r['run_id']} {label}" + (f"  {why}" if why else ""))
    # 0 only when the folder holds the whole study, done: a script tells a partial folder by the code
    return EXIT_OK if count["ok"] == len(runs) else EXIT_RUNS_FAILED


def _studies_status(d: Path, rows: list) -> int:
    """A folder of study folders (such as `cosim reproduce` writes): one line per study, and the worst
    code of them: 0 when every study is done, 3 otherwise."""
    w = max(len(r.name) for r in rows)
    done = sum(1 for r in rows if r.state == "done")
    print(f"{d}: {len(rows)} stud{'ies' if len(rows) != 1 else 'y'}: {done} done" + "".join(
        f", {n} {k}" for k in ("failed", "running", "pending", "not started", "unreadable")
        if (n := sum(1 for r in rows if r.state == k))))
    for r in rows:
        print(f"  {r.name:<{w}}  {r.state:<11}  {r.detail}")
    if done < len(rows):
        print(f"  (`cosim status {d}/NAME` lists a study's runs and says whether they are current)")
    return EXIT_OK if done == len(rows) else EXIT_RUNS_FAILED


def _calibration_status(d: Path) -> int:
    from .identify import calibration_status
    st = calibration_status(d)
    print(f"{d}: calibration '{st['study']}': {st['complete']} of {st['trials']} trials complete"
          + (f", {st['pending']} asked and pending" if st["pending"] else "")
          + (f"; best trial {st['best_trial']}, score D = {st['best_score']:.3f}" if st["best_trial"] is not None
             else ""))
    if st["holder"]:
        print(f"  in use: {st['holder']}")
    for b in st["batches"]:
        print(f"  {b['name']}: {b['ok']} of {b['runs']} runs done" + (f", {b['failed']} failed" if b["failed"] else ""))
    return EXIT_OK if st["complete"] >= st["trials"] else EXIT_RUNS_FAILED


def cmd_export(a) -> int:
    from cosim.export import export_csv
    tables = [t.strip() for t in a.tables.split(",") if t.strip()] if a.tables else None
    res = export_csv(a.dir, a.out, tables)
    for rid, why in res.left_out.items():
        print(f"cosim: warning: run {rid} is {'not run yet' if why == 'not run' else f'incomplete ({why})'} and "
              f"not exported; rerun the study to complete it", file=sys.stderr)
    print(f"{len(res.files)} CSV file(s) of {res.runs} run(s) in {res.out}")
    return EXIT_RUNS_FAILED if res.left_out else EXIT_OK


def cmd_animate(a) -> int:
    from .motion import check_window, pick_run
    out = Path(a.output)
    if out.suffix.lower() != ".webm":
        raise CliError(f"animate -o {a.output}: the animation is a WebM video (VP9); give a .webm file")
    rm = pick_run(a.dir, a.run)
    check_window(rm, a.t_from, a.t_to)
    from .animation import AnimationError, write_animation
    try:
        path = write_animation(rm.motion, out, rm.body_parameters, a.t_from, a.t_to, title=rm.title)
    except AnimationError as e:
        raise CliError(f"animate {a.dir} run {rm.run_id}: {e}") from None
    print(path)
    return EXIT_OK


def cmd_report(a) -> int:
    from .report import incomplete_runs, study_folders, write_index, write_report
    from cosim.results import read_manifest
    d = Path(a.dir)
    if not (d / "manifest.json").exists() and d.is_dir() and study_folders(d):
        # a folder of study folders: every study's report and an index linking them
        errors: list = []
        path = write_index(d, a.output, a.format, errors)
        for sub, why in errors:
            print(f"cosim: warning: {sub}: no report ({why})", file=sys.stderr)
        partial = bool(errors)
        for sub in set(study_folders(d)) - {f for f, _ in errors}:
            for rid, why in incomplete_runs(sub).items():
                partial = True
                print(f"cosim: warning: {sub.name}: run {rid} is incomplete ({why}) and left out of the report; "
                      f"rerun the study to recompute it", file=sys.stderr)
        print(path)
        return EXIT_RUNS_FAILED if partial else EXIT_OK
    if not (d / "calibration.json").is_file():
        read_manifest(a.dir)  # a clear error when DIR is not a cosim folder
    path = write_report(a.dir, a.output, a.format)
    left_out = incomplete_runs(a.dir)
    for rid, why in left_out.items():
        print(f"cosim: warning: run {rid} is incomplete ({why}) and left out of the report; rerun the study "
              f"to recompute it", file=sys.stderr)
    print(path)
    # written, but without some runs: the same code as a run with failed runs
    return EXIT_RUNS_FAILED if left_out else EXIT_OK


def cmd_reproduce(a) -> int:
    from cosim.batch import check_options
    from .reproduce import reproduce, write_reproduction_report
    check_options(a.workers, a.scheduler, a.timeout)
    out = Path(a.out) if a.out else Path("results") / ("reproduce-quick" if a.quick else "reproduce")
    setting = Path(a.setting) if a.setting else None
    results = reproduce(out, quick=a.quick, setting=setting, progress=not a.no_progress, serial=a.serial,
                        workers=a.workers, scheduler=a.scheduler, timeout_s=a.timeout, force=a.force,
                        retry_failed=a.retry_failed, dask=a.dask)
    for r in results:
        print(f"{r.name}: {r.ok} of {r.total} runs ok" + (f", {r.failed} failed" if r.failed else "")
              + f" ({r.wall_s / 60:.1f} min)")
    print(f"report: {write_reproduction_report(out, results, a.quick, setting)}")
    return EXIT_OK if all(r.ok == r.total for r in results) else EXIT_RUNS_FAILED


def _override_options(r: argparse.ArgumentParser) -> None:
    r.add_argument("--set", action="append", metavar="NAME=VALUE", default=[],
                   help="a value over the study file's, checked as the file's (repeatable): UNIT.PARAMETER "
                        "(body.f=2.6, controller.T_st=0.28), a composite (system.knees=animal) or TABLE.FIELD "
                        "(study.scheme=jacobi, record.motion=true); recorded in the manifest and the runs' identity")
    r.add_argument("--duration", type=float, metavar="SECONDS", help="every run's duration (study.duration_s; "
                   "single and grid studies), like fmpy's --stop-time")
    r.add_argument("--step-size", type=float, metavar="SECONDS", help="the macro step h (study.step_size_s), like "
                   "fmpy's --step-size")


def _execution_options(r: argparse.ArgumentParser) -> None:
    r.add_argument("--no-progress", action="store_true", help="no progress output")
    g = r.add_mutually_exclusive_group()
    g.add_argument("--workers", type=int, help="run processes on this machine (default: one per core)")
    g.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="run on an existing Dask cluster")
    g.add_argument("--serial", action="store_true", help="one run process, one run after another")
    r.add_argument("--dask", action="store_true", help="run on an embedded Dask LocalCluster (with --workers "
                   "processes) instead of this machine's run processes: the Dask code path and its dashboard")
    r.add_argument("--timeout", type=float, metavar="SECONDS", help="fail a run after this much wall time "
                   "(a rerun retries it)")
    r.add_argument("--force", action="store_true", help="accept an output folder computed under another identity "
                   "(or study): its old runs are moved to DIR/superseded/")
    r.add_argument("--retry-failed", action="store_true", help="rerun every failed run (transient failures such "
                   "as timeouts and crashes are always retried)")


class Parser(argparse.ArgumentParser):
    """argparse's parser whose errors name the choice or option probably meant (cosim.suggest)."""

    def error(self, message: str):
        from cosim.suggest import close_matches
        m = re.search(r"invalid choice: '([^']*)' \(choose from (.*)\)", message)
        if m:
            choices = re.findall(r"'([^']*)'", m.group(2))
            near = close_matches(m.group(1), choices)
            if near:
                message += f"; did you mean {' or '.join(repr(n) for n in near)}?"
        m = re.search(r"unrecognized arguments: (.*)", message)
        if m:
            options = {o for p in _parsers(self) for a in p._actions for o in a.option_strings}
            for word in m.group(1).split():
                near = close_matches(word.split("=")[0], options) if word.startswith("-") else []
                if near:
                    message += f"; {word}: did you mean {' or '.join(near)}?"
        super().error(message)


def _parsers(p: argparse.ArgumentParser):
    yield p
    for a in p._actions:
        if isinstance(a, argparse._SubParsersAction):
            for sp in a.choices.values():
                yield from _parsers(sp)


def version() -> str:
    """This distribution's name and version (the installed metadata, else the core's version)."""
    from importlib import metadata
    try:
        return f"quadruped-cosim {metadata.version('quadruped-cosim')}"
    except metadata.PackageNotFoundError:
        from cosim import __version__
        return f"quadruped-cosim {__version__}"


def parser() -> argparse.ArgumentParser:
    p = Parser(prog="cosim", description="Co-simulation of the Aoi et al. (2011) quadruped: "
               "Exudyn body + controller FMU, studies, reports.")
    p.add_argument("--version", action="version", version=version(), help="print the version and exit")
    sub = p.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run", help="run a study file", description="Run a study; completed runs in the output "
                       "folder are kept and not recomputed.")
    r.add_argument("study", help="study TOML file, or an SSP file (cosim export-ssp) run as a single study")
    r.add_argument("--out", help="output folder (default results/<study>)")
    r.add_argument("--quick", action="store_true", help="use the study's [quick] variant")
    r.add_argument("--report", action="store_true", help="write report.html when done")
    _override_options(r)
    _execution_options(r)
    r.add_argument("--allow-long", action="store_true", help="allow runs longer than the documented maximum "
                   "duration")
    r.set_defaults(fn=cmd_run)
    rr = sub.add_parser("reproduce", help="run the Fig. 5-8 studies and write one report with the scorecard",
                        description="Run studies/fig5..fig8 (validated first, then one after another) into "
                                    "OUT/<study>, write each study's report and OUT/report.html, whose first table "
                                    "is the scorecard against the paper. Rerunning resumes.")
    rr.add_argument("--quick", action="store_true", help="the studies' [quick] variants (at most ~10 min on 2 "
                    "cores)")
    rr.add_argument("--out", help="output folder (default results/reproduce or results/reproduce-quick)")
    rr.add_argument("--setting", metavar="TOML", help="[UNIT.parameters] tables laid over every study, e.g. a "
                    "calibration's best.toml (the merged studies are written to OUT/studies/)")
    _execution_options(rr)
    rr.set_defaults(fn=cmd_reproduce)
    st = sub.add_parser("status", help="done, failed and pending runs of an output folder (or of a folder of them)",
                        description="Compare an output folder with its manifest: which runs are done, failed "
                                    "or still pending. Given a folder of study folders (cosim reproduce's), one "
                                    "line per study: done, failed, pending, running or not started.")
    st.add_argument("dir", help="a study's output folder, or a folder of them")
    st.set_defaults(fn=cmd_status)
    v = sub.add_parser("validate", help="check a study without running it",
                       description="Parse the study, build/load the controller FMU, check every connection "
                                   "and parameter, and initialise the units once.")
    v.add_argument("study", help="study TOML file, or an SSP file (checked as `cosim run` would, short of running)")
    v.add_argument("--quick", action="store_true", help="check the [quick] variant")
    v.add_argument("--allow-long", action="store_true", help="allow runs longer than the documented maximum")
    _override_options(v)
    v.set_defaults(fn=cmd_validate)
    i = sub.add_parser("inspect", help="list an FMU's variables, or an SSP file's contents",
                       description="Show an FMU's interface, or with --contract check it against a contract (exit "
                       "0 only when it conforms, 4 if not). Given an SSP file: its components (FMU, sha256, size), "
                       "connections and parameter sets with their values.")
    i.add_argument("fmu", help="an FMU, or an SSP file")
    i.add_argument("--contract", choices=["quadruped-controller"],
                   help="check conformance to this contract (docs/controller-contract.md) and print a table")
    i.add_argument("--behaviour", action="store_true", help="with --contract: also drive the FMU alone with "
                   "scripted contacts and check what the body needs (t = 0 posture, knee directions, phase rate, "
                   "swing lift, stance direction, continuity, landing counters), PASS/FAIL with the numbers")
    i.set_defaults(fn=cmd_inspect)
    f = sub.add_parser("fmu", help="FMU tools", description="Build the built-in controller FMUs.")
    fs = f.add_subparsers(dest="fmu_cmd", required=True)
    b = fs.add_parser("build", help="build a built-in FMU (PhaseResetCPG, KuramotoCPG, PyOpenLoopGait, "
                                    "QuadrupedBody) or your own pythonfmu script",
                      description="C controllers: generate modelDescription.xml and the value-reference table, "
                                  "compile with strict warnings and write fmus/<name>.fmu (sources included). "
                                  "PyOpenLoopGait: package controllers/py_open_loop_gait.py with pythonfmu. "
                                  "QuadrupedBody: the Exudyn body as an FMU (pythonfmu; fixed step 0.1 ms; needs "
                                  "Python with exudyn and numba where it runs: a host that is not Python starts "
                                  "$QUADRUPED_BODY_PYTHON, else the interpreter that built it).")
    b.add_argument("--name", default=None,
                   help="built-in to build: PhaseResetCPG (default), KuramotoCPG, PyOpenLoopGait or QuadrupedBody; "
                        "with --pythonfmu, the FMU's file name (default: the script's Fmi2Slave class)")
    b.add_argument("--pythonfmu", metavar="SCRIPT", help="build your own pythonfmu script: pythonfmu, then the "
                   "model description completed from the script's UNITS table (units, InitialUnknowns)")
    b.add_argument("--c", metavar="FOLDER", help="build your own C controller on the framework: FOLDER holds "
                   "model.h (defining FW_MODEL), its .c files (implementing controllers/src/fw_model.h) and "
                   "variables.py (MODEL = ModelDef(...)); docs/writing-a-controller.md")
    b.add_argument("--all", action="store_true", help="build every built-in FMU")
    b.add_argument("--out", help="output folder (default fmus/)")
    b.set_defaults(fn=cmd_fmu_build)
    x = sub.add_parser("export-ssp", help="write one run of a study as an SSP 1.0 file (FMUs, connections, "
                       "parameters)", description="Write SystemStructure.ssd (every unit as an FMU component, its "
                       "connectors, the connections, a DefaultExperiment), the FMUs and the run's parameter values "
                       "(SSV) into one .ssp archive; the body is exported as QuadrupedBody.fmu. `cosim run FILE.ssp` "
                       "runs it back.")
    x.add_argument("study")
    x.add_argument("-o", "--output", required=True, help="the .ssp file to write")
    x.add_argument("--run", type=int, default=0, help="which run of the study (default 0, the first)")
    x.add_argument("--quick", action="store_true", help="the study's [quick] variant")
    x.add_argument("--allow-long", action="store_true", help="allow runs longer than the documented maximum")
    x.set_defaults(fn=cmd_export_ssp)
    rp = sub.add_parser("report", help="write the report of an output folder (or an index of many)",
                        description="Write a self-contained HTML report of a study folder: a headline, the "
                                    "scorecard against the paper, the paper's figures, the tables; figures also "
                                    "as DIR/figures/*.svg|png, tables as DIR/tables/*.csv. Given a folder of "
                                    "study folders, write each one's report and DIR/index.html linking them.")
    rp.add_argument("dir", help="a study's output folder (with manifest.json), or a folder of them")
    rp.add_argument("--format", choices=["html", "md"], default="html",
                    help="html (default): report.html; md: report.md, a Markdown summary (headline, scorecard, "
                         "table of figures)")
    rp.add_argument("--output", help="report path (default DIR/report.html, DIR/report.md, or DIR/index.html)")
    rp.set_defaults(fn=cmd_report)
    e = sub.add_parser("export", help="write a results folder's tables as CSV files",
                       description="Write the tables of every complete run of a results folder as CSV: "
                                   "OUT/runs.csv (one row per run) and OUT/<run_id>/<table>.csv (events, timeseries, "
                                   "motion, ...); the values read back equal to the Parquet files'.")
    e.add_argument("dir", help="a study's output folder (with manifest.json)")
    e.add_argument("--format", choices=["csv"], default="csv", help="csv (the default, and the only one so far)")
    e.add_argument("--out", help="output folder (default DIR/csv)")
    e.add_argument("--tables", metavar="NAME,...", help="only these tables (e.g. events,timeseries; runs for "
                   "runs.csv); default: all")
    e.set_defaults(fn=cmd_export)
    an = sub.add_parser("animate", help="write the stick-figure animation of a run's recorded motion (WebM)",
                        description="Draw a run's recorded motion (both bodies, the waist, the legs with hip, knee "
                                    "and tip, each foot filled while in contact) and its footfall diagram, frame by "
                                    "frame, as a WebM video that plays at real time. The run needs its motion "
                                    "recorded ([record] motion, on by default for runs up to 150 s).")
    an.add_argument("dir", help="a study's output folder")
    an.add_argument("--run", metavar="ID", help="the run: its id (or a unique prefix) or its index; default: "
                    "the folder's only run")
    an.add_argument("--from", dest="t_from", type=float, metavar="T", help="start of the window (s; default: 2 s "
                    "before its end)")
    an.add_argument("--to", dest="t_to", type=float, metavar="T", help="end of the window (s; default: the end "
                    "of the run)")
    an.add_argument("-o", "--output", required=True, metavar="FILE.webm", help="the video to write")
    an.set_defaults(fn=cmd_animate)
    return p


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    try:
        return args.fn(args)
    except CosimError as e:  # bad input: the core's errors and the application's (StudyError, CliError) alike
        print(f"cosim: error: {e}", file=sys.stderr)
        return EXIT_USAGE
    except BrokenPipeError:  # e.g. `cosim inspect X | head`
        sys.stderr.close()
        return 0
    except KeyboardInterrupt:
        print("cosim: interrupted; completed runs are saved, rerun the same command to resume", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception as e:  # a bug, not bad input: still one line, unless asked for the traceback
        if os.environ.get("COSIM_DEBUG"):
            raise
        print(f"cosim: internal error: {type(e).__name__}: {e} (set COSIM_DEBUG=1 for the traceback)",
              file=sys.stderr)
        return EXIT_INTERNAL


if __name__ == "__main__":
    sys.exit(main())

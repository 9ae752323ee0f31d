"""The command line with the habits of fmpy and OSP cosim-cli (issue 24): --version, values over a study
file's (--set, --duration, --step-size) that are checked as the file's and are part of the run's
identity, CSV export, status of a folder of studies, did-you-mean, one progress line per finished run
in a log, the README's commands as they run, the FMU build said, result files readable by the group,
and `cosim animate`.

Runs are 0.2 s long; the studies of one module share two results folders.
"""
from __future__ import annotations

import json
import os
import re
import shlex
import shutil
import stat
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from quadruped.cli import main as cosim_main, parser

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"

STUDY = """
[study]
name = "conv"
kind = "{kind}"
duration_s = 0.2
[controller]
fmu = "{fmu}"
[controller.parameters]
ramp_time = 0.1
[body.parameters]
f = 2.6
[initial]
delta_13 = 3.1
[record]
every_steps = 100
{tail}
[quick.body.parameters]
f = 2.4
"""


def write_study(d: Path, fmu, kind="single", tail="", name="s.toml") -> Path:
    p = d / name
    p.write_text(STUDY.format(kind=kind, fmu=fmu, tail=tail))
    return p


def cli(capsys, *args) -> tuple[int, str, str]:
    code = cosim_main([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


def cli_proc(*args, cwd=None, env=None, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "quadruped.cli", *map(str, args)], capture_output=True, text=True,
                          timeout=600, cwd=cwd, env={**os.environ, **(env or {})}, **kw)


def no_traceback(err: str) -> None:
    assert "Traceback" not in err and "internal error" not in err, err


def manifest(d: Path) -> dict:
    return json.loads((d / "manifest.json").read_text())


@pytest.fixture(scope="module")
def single(tmp_path_factory, cpg_fmu):
    """One 0.2 s run with the file's values and one with --set body.f=2.8 (default folders, cwd = the
    study's folder), both with the motion recorded (the default for short runs)."""
    d = tmp_path_factory.mktemp("single")
    p = write_study(d, cpg_fmu)
    plain = cli_proc("run", p, "--serial", "--no-progress", cwd=d)
    assert plain.returncode == 0, plain.stderr
    over = cli_proc("run", p, "--serial", "--no-progress", "--set", "body.f=2.8", cwd=d)
    assert over.returncode == 0, over.stderr
    return d, p, d / "results" / "s", over


@pytest.fixture(scope="module")
def grid(tmp_path_factory, cpg_fmu):
    """A two-run grid without the motion recorded (--set record.motion=false), its progress logged to a file."""
    d = tmp_path_factory.mktemp("grid")
    p = write_study(d, cpg_fmu, kind="grid", tail='[grid]\nparameters = { "controller.swing_height" = [0.015, 0.016] }\n')
    log = d / "log.txt"
    with open(log, "w") as f:
        r = subprocess.run([sys.executable, "-m", "quadruped.cli", "run", str(p), "--out", str(d / "out"), "--workers",
                            "2", "--set", "record.motion=false"], stdout=subprocess.PIPE, stderr=f, text=True,
                           timeout=600)
    assert r.returncode == 0, log.read_text()
    return d, p, d / "out", log.read_text()


# ------------------------------------------------------------------ --version

def test_version_names_the_package_and_its_version():
    r = cli_proc("--version")
    want = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == f"{want['name']} {want['version']}"


def test_run_with_report_prints_the_reports_verdict(single):
    """`cosim run STUDY --report` answers the study's question on the terminal: the report's verdict,
    word for word, on the line after the report's path (the runs are kept: only the report is written)."""
    d, p, plain, _ = single
    r = cli_proc("run", p, "--serial", "--no-progress", "--report", cwd=d)
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    at = lines.index(f"report: {Path('results') / 's' / 'report.html'}")
    kind, said = lines[at + 1].split(": ", 1)
    from quadruped import headline, study_data
    h = headline.headline(study_data.load(plain))
    assert (kind, said) == (h.verdict_kind, h.verdict) and said.startswith("Not settled after 0.2 s (only 1 RH landing after 0 s")
    import html
    assert html.escape(said) in (plain / "report.html").read_text()


# ------------------------------------------------------------------ --set, --duration, --step-size

def test_an_override_is_part_of_the_identity_and_the_manifest(single):
    d, p, plain, over = single
    folders = sorted(f.name for f in (d / "results").iterdir())
    assert len(folders) == 2 and folders[0] == "s" and folders[1].startswith("s-set-"), folders
    changed = d / "results" / folders[1]
    assert "overrides: body.f=2.8" in over.stderr
    m0, m1 = manifest(plain), manifest(changed)
    assert "overrides" not in m0 and m1["overrides"] == {"body.f": 2.8}
    assert m0["runs"][0]["run_id"] != m1["runs"][0]["run_id"]
    r0, r1 = pd.read_parquet(plain / "runs.parquet"), pd.read_parquet(changed / "runs.parquet")
    assert r0.loc[0, "body.f"] == 2.6 and r1.loc[0, "body.f"] == 2.8
    assert "overrides" not in r0 and r1.loc[0, "overrides"] == "body.f=2.8"
    # status plans the study again with the recorded overrides: current, done
    r = cli_proc("status", changed)
    assert r.returncode == 0 and "1 done" in r.stdout and "STALE" not in r.stdout, r.stdout + r.stderr


def test_an_override_equal_to_the_files_value_is_still_another_identity(single, capsys):
    from quadruped.runs import batch
    from quadruped.study import load_study
    from quadruped.study.overrides import from_options
    d, p, plain, _ = single
    same = batch(load_study(p, overrides=from_options(["body.f=2.6"]))).runs[0]
    assert same.config.unit("body").parameters["f"] == 2.6
    assert same.run_id != manifest(plain)["runs"][0]["run_id"]
    # into the file's own folder, it is refused as another identity rather than mixed with it
    code, _, err = cli(capsys, "run", p, "--out", plain, "--set", "body.f=2.6", "--serial", "--no-progress")
    assert code == 2 and "refusing to mix" in err and "overrides" in err, err


def test_overrides_win_over_the_quick_variant_and_set_composites_and_the_duration(tmp_path, cpg_fmu):
    from quadruped.study import load_study
    from quadruped.study.overrides import from_options
    p = write_study(tmp_path, cpg_fmu)
    assert load_study(p, quick=True).runs()[0].unit("body").parameters["f"] == 2.4
    s = load_study(p, quick=True, overrides=from_options(["body.f=2.9", "system.knees=animal",
                                                          "study.scheme=jacobi"], duration_s=0.5, step_size_s=2e-5))
    (r,) = s.runs()
    assert r.unit("body").parameters["f"] == 2.9
    # the composite sets both units' knee directions (quadruped.parameters.KNEES["animal"] = (-1, 1))
    assert (r.unit("body").parameters["knee_dir_fore"], r.unit("body").parameters["knee_dir_hind"]) == (-1.0, 1.0)
    assert (r.unit("controller").parameters["knee_dir_fore"], r.unit("controller").parameters["knee_dir_hind"]) \
        == (-1.0, 1.0)
    assert r.scheme == "jacobi" and r.step_size_s == 2e-5 and r.steps == 25000
    assert s.overrides == {"body.f": 2.9, "study.duration_s": 0.5, "study.scheme": "jacobi",
                           "study.step_size_s": 2e-5, "system.knees": "animal"}


BAD_SETS = [
    # (arguments, what the message must say)
    (["--set", "controller.T_stt=0.28"], ["--set controller.T_stt=0.28", "did you mean 'T_st'?", "more)"]),
    (["--set", "bdy.f=2.6"], ["--set bdy.f=2.6", "did you mean 'body'?"]),
    (["--set", "body.f=soft"], ["--set body.f=soft", "must be a number"]),
    (["--set", "body.f=nan"], ["--set body.f=nan", "finite"]),
    (["--set", "system.knees=sideways"], ["--set system.knees=sideways", "mirrored, forward, backward, animal"]),
    (["--set", "system.kness=animal"], ["did you mean 'system.knees'?"]),
    (["--set", "study.duraton_s=1"], ["--set study.duraton_s=1", "did you mean 'duration_s'?"]),
    (["--set", "study.scheme=3"], ["study.scheme must be str"]),
    (["--set", "controller.beta=0.7"], ["controller.T_st"]),
    (["--set", "f=2.6"], ["--set f=2.6", "UNIT.PARAMETER"]),
    (["--set", "body.f=2.6", "--set", "body.f=2.7"], ["given twice"]),
    (["--set", "system.hip_height=0.06", "--set", "controller.hip_height=0.05"], ["sets controller.hip_height"]),
    (["--duration", "0.20005"], ["(--duration 0.20005)", "whole number of steps"]),
    (["--duration", "-1"], ["(--duration -1)", "must be > 0"]),
    (["--duration", "1e9"], ["(--duration 1e+09)", "--allow-long"]),
    (["--step-size", "0"], ["(--step-size 0)", "must be > 0"]),
]


@pytest.mark.parametrize("args, says", BAD_SETS, ids=[" ".join(a) for a, _ in BAD_SETS])
def test_a_bad_override_is_refused_naming_the_option(tmp_path, capsys, cpg_fmu, args, says):
    p = write_study(tmp_path, cpg_fmu)
    for cmd in ("validate", "run"):
        code, out, err = cli(capsys, cmd, p, *args, *(["--out", tmp_path / "o"] if cmd == "run" else []))
        assert code == 2, (cmd, out, err)
        no_traceback(err)
        line = err.strip().splitlines()[-1]
        for s in says:
            assert s in line, (cmd, s, line)
        assert len(line) < 400, line   # a short list of names, not every parameter
    assert not (tmp_path / "o" / "parts").exists()


def test_a_duration_is_refused_for_a_study_whose_schedule_sets_it(capsys):
    code, _, err = cli(capsys, "validate", ROOT / "studies" / "fig5_waist_stiffness.toml", "--quick", "--duration", "2")
    assert code == 2 and "--duration 2" in err and "a ramp study" in err, err


# ------------------------------------------------------------------ did you mean, in the study file and the CLI

def test_unknown_names_in_a_study_file_say_what_was_meant(tmp_path, capsys, cpg_fmu):
    cases = [("duration_s = 0.2", "duraton_s = 1\nduration_s = 0.2", "study.duraton_s",
              "did you mean 'duration_s'?"),
             ("ramp_time = 0.1", "ramp_time = 0.1\nT_stt = 0.28", "controller.parameters.T_stt",
              "did you mean 'T_st'?"),
             ("f = 2.6", "f = 2.6\nkappa_lg = 8", "body.parameters.kappa_lg", "did you mean 'kappa_leg'?"),
             ("[initial]", "[initail]\nx = 1\n[initial]", "[initail]", "did you mean 'initial'?")]
    for old, new, fld, hint in cases:
        p = write_study(tmp_path, cpg_fmu)
        p.write_text(p.read_text().replace(old, new, 1))
        code, _, err = cli(capsys, "validate", p)
        line = err.strip().splitlines()[-1]
        assert code == 2 and f"{p}: {fld}: " in line and hint in line and len(line) < 400, line
        no_traceback(err)


def test_a_grid_axis_that_is_not_a_parameter_is_named_before_anything_runs(tmp_path, capsys, cpg_fmu):
    p = write_study(tmp_path, cpg_fmu, kind="grid", tail='[grid]\nparameters = { "controller.swing_heigth" = [0.01] }\n')
    code, _, err = cli(capsys, "validate", p)
    assert code == 2 and "[grid] controller.swing_heigth" in err and "did you mean 'swing_height'?" in err, err


def test_unknown_commands_choices_and_options_say_what_was_meant():
    for args, hint in ((["rn"], "did you mean 'run'?"), (["exprot", "x"], "did you mean 'export'"),
                       (["inspect", "x.fmu", "--contract", "quadruped-controler"],
                        "did you mean 'quadruped-controller'?"),
                       (["run", "x.toml", "--durration", "5"], "--durration: did you mean --duration?"),
                       (["fmu", "build", "--name", "PhaseResetCGP"], "did you mean 'PhaseResetCPG'?")):
        r = cli_proc(*args)
        assert r.returncode == 2 and hint in r.stderr, (args, r.stderr)
        no_traceback(r.stderr)


# ------------------------------------------------------------------ export

def test_export_writes_every_runs_tables_as_csv_equal_to_the_parquet(grid, capsys, tmp_path):
    _, _, out, _ = grid
    code, stdout, err = cli(capsys, "export", out, "--format", "csv", "--out", tmp_path / "csv")
    assert code == 0, err
    man = manifest(out)
    ids = [r["run_id"] for r in man["runs"]]
    runs = pd.read_csv(tmp_path / "csv" / "runs.csv")
    assert runs["run_id"].tolist() == ids and not [c for c in runs.columns if c.startswith("part_")]
    for table in ("events", "timeseries"):
        merged = pd.read_parquet(out / f"{table}.parquet")
        for rid in ids:
            got = pd.read_csv(tmp_path / "csv" / rid / f"{table}.csv")
            want = merged[merged["run_id"] == rid].drop(columns=["run_id"]).reset_index(drop=True)
            assert list(got.columns) == list(want.columns) and len(got) == len(want) > 0
            for c in want.select_dtypes("number").columns:   # bit for bit (NaN where NaN)
                assert np.array_equal(got[c].to_numpy(), want[c].to_numpy(), equal_nan=True), (table, c)
            pd.testing.assert_frame_equal(got, want, check_dtype=False, check_exact=True)
    assert not (tmp_path / "csv" / ids[0] / "motion.csv").exists()  # not recorded in this folder
    assert f"{2 * 2 + 1} CSV file(s) of 2 run(s)" in stdout


def test_export_refuses_what_is_not_a_results_folder_and_says_when_runs_are_missing(grid, tmp_path, capsys):
    _, _, out, _ = grid
    (tmp_path / "empty").mkdir()
    code, _, err = cli(capsys, "export", tmp_path / "empty", "--format", "csv")
    assert code == 2 and "manifest.json" in err and "empty" in err, err
    code, _, err = cli(capsys, "export", out, "--tables", "event")
    assert code == 2 and "did you mean 'events'?" in err, err
    r = cli_proc("export", out, "--format", "xlsx")
    assert r.returncode == 2 and "invalid choice: 'xlsx'" in r.stderr, r.stderr
    studies = tmp_path / "studies"
    shutil.copytree(out, studies / "a")
    code, _, err = cli(capsys, "export", studies)
    assert code == 2 and "a folder of 1 study folder" in err and str(studies / "a") in err, err
    rid = manifest(out)["runs"][1]["run_id"]
    (studies / "a" / "parts" / rid / "run.json").unlink()
    code, stdout, err = cli(capsys, "export", studies / "a")
    assert code == 3 and f"run {rid} is not run yet" in err and "of 1 run(s)" in stdout, (stdout, err)


# ------------------------------------------------------------------ status of a folder of studies

def _readme_exit_codes() -> dict[int, str]:
    text = README.read_text()
    table = text[text.index("Exit codes of `cosim`"):]
    table = table[:table.index("\n\n", table.index("| code |"))]
    return {int(c): m for c, m in re.findall(r"^\| (\d+) \| (.+?) \|$", table, re.M)}


def test_status_of_a_folder_of_studies_lists_each_and_exits_with_the_worst(grid, single, tmp_path):
    codes = _readme_exit_codes()
    assert "folder of studies" in codes[3] and "cosim status" in codes[3]
    _, _, out, _ = grid
    root = tmp_path / "reproduce-quick"
    shutil.copytree(out, root / "fig5_waist_stiffness")
    shutil.copytree(single[2], root / "fig6_duty_factor")
    r = cli_proc("status", root)
    lines = r.stdout.splitlines()
    assert r.returncode == 3, r.stdout + r.stderr   # the other two figures are not started
    assert lines[0] == f"{root}: 4 studies: 2 done, 2 not started", lines
    assert re.search(r"fig5_waist_stiffness\s+done\s+2 of 2 runs done", r.stdout)
    assert re.search(r"fig7_return_maps\s+not started", r.stdout) and "fig8_body_parameters" in r.stdout
    # a damaged run makes its study pending; without the reproduction's names nothing is 'not started'
    plain = tmp_path / "two"
    shutil.copytree(out, plain / "a")
    shutil.copytree(out, plain / "b")
    rid = manifest(out)["runs"][0]["run_id"]
    (plain / "b" / "parts" / rid / "events.parquet").write_bytes(b"garbage")
    r = cli_proc("status", plain)
    assert r.returncode == 3 and re.search(r"b\s+pending\s+1 of 2 runs done, 1 pending \(1 incomplete\)", r.stdout), \
        r.stdout
    shutil.rmtree(plain / "b")
    r = cli_proc("status", plain)
    assert r.returncode == 0 and r.stdout.splitlines()[0] == f"{plain}: 1 study: 1 done", r.stdout


# ------------------------------------------------------------------ progress in a log

def test_a_log_gets_one_progress_line_per_finished_run(grid):
    *_, log = grid
    lines = [line for line in log.splitlines() if line.startswith("runs: ")]
    assert len(lines) == 2, log
    assert lines[0].startswith("runs: 1/2 done (50%), 0 failed") and lines[1].startswith("runs: 2/2 done (100%)")
    assert "\r" not in log


# ------------------------------------------------------------------ the README's commands

def _code_lines(text: str) -> list[str]:
    """The lines of the README's code blocks (indented by four spaces, or fenced)."""
    out, fenced = [], False
    for line in text.splitlines():
        if line.startswith("```"):
            fenced = not fenced
            continue
        if fenced or line.startswith("    "):
            out.append(line.strip())
    return out


def _commands(prog: str, lines: list[str]) -> list[list[str]]:
    cmds = []
    for line in lines:
        for part in re.split(r"&&|;", line.split(" #", 1)[0]):
            if part.strip().startswith(prog + " "):
                cmds.append(shlex.split(part.strip()))
    return cmds


def test_every_cosim_command_of_the_readme_parses():
    text = README.read_text()
    cmds = _commands("cosim", _code_lines(text))
    # and the commands written inline, where they are not a synopsis ([--run ID], FILE.webm placeholders)
    cmds += [w for w in (shlex.split(c) for c in re.findall(r"`(cosim [^`]+)`", text) if "[" not in c) if len(w) >= 3]
    assert len(cmds) >= 30, cmds
    p = parser()
    for words in cmds:
        try:
            p.parse_args(words[1:])
        except SystemExit as e:
            if e.code != 0 or words[1:] != ["--version"]:   # --version prints and exits 0
                pytest.fail(f"README: `{' '.join(words)}` does not parse (exit {e.code})")


def test_every_command_of_the_cli_is_in_the_readme():
    sub = next(a for a in parser()._actions if a.dest == "cmd")
    text = README.read_text()
    for name in sub.choices:
        assert f"cosim {name} " in text or f"cosim {name}`" in text, name
    for opt in ("--version", "--set", "--duration", "--step-size", "--from", "--to", "--run", "--tables"):
        assert opt in text, opt


def test_the_readmes_fmpy_simulate_lines_write_a_file(tmp_path, cpg_fmu):
    lines = [line for line in _code_lines(README.read_text()) if "fmpy simulate" in line]
    assert len(lines) >= 2
    for line in lines:
        assert "--output-file" in line, line  # headless: without a file it prints nothing
    (tmp_path / "fmus").mkdir()
    shutil.copy(cpg_fmu, tmp_path / "fmus" / "PhaseResetCPG.fmu")
    (line,) = [line for line in lines if "PhaseResetCPG.fmu" in line]
    words = shlex.split(line.split(" #", 1)[0])
    assert words[:3] == ["python3", "-m", "fmpy"]
    r = subprocess.run([sys.executable, *words[1:]], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    out = tmp_path / words[words.index("--output-file") + 1]
    df = pd.read_csv(out)
    assert df["time"].iloc[0] == 0 and df["time"].iloc[-1] == pytest.approx(2.0) and "phase_1" in df


# ------------------------------------------------------------------ the FMU build is said

def test_building_the_builtin_fmu_is_said_on_stderr(tmp_path, cpg_fmu):
    p = write_study(tmp_path, "builtin:PhaseResetCPG")
    env = {"COSIM_FMU_DIR": str(tmp_path / "fmus")}
    r = cli_proc("validate", p, env=env, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    said = [line for line in r.stderr.splitlines() if line.startswith("cosim: building ")]
    assert said == ["cosim: building fmus/PhaseResetCPG.fmu from " + str(ROOT / "controllers" / "src")
                    + " (missing) ..."], r.stderr
    assert (tmp_path / "fmus" / "PhaseResetCPG.fmu").is_file()
    r = cli_proc("validate", p, env=env, cwd=tmp_path)
    assert r.returncode == 0 and "building" not in r.stderr, r.stderr


# ------------------------------------------------------------------ result files readable by the group

def test_result_files_get_the_mode_open_would_give(single, tmp_path):
    from cosim.results import write_json
    *_, plain, _ = single
    mask = os.umask(0o022)
    os.umask(mask)
    files = [f for f in plain.rglob("*") if f.is_file() and f.name != ".lock"]
    assert {f.name for f in files} >= {"manifest.json", "runs.parquet", "events.parquet", "run.json"}
    for f in files:
        assert stat.S_IMODE(f.stat().st_mode) == 0o666 & ~mask, (f, oct(f.stat().st_mode))
    # another umask is respected: 0027 gives 0640
    r = subprocess.run([sys.executable, "-c", f"import os; os.umask(0o027)\nfrom cosim.results import write_json\n"
                        f"write_json({{'a': 1}}, __import__('pathlib').Path({str(tmp_path / 'm.json')!r}))"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert stat.S_IMODE((tmp_path / "m.json").stat().st_mode) == 0o640
    write_json({"a": 1}, tmp_path / "n.json")
    assert stat.S_IMODE((tmp_path / "n.json").stat().st_mode) == 0o666 & ~mask


# ------------------------------------------------------------------ animate

def test_animate_writes_the_runs_motion_as_a_video(single, tmp_path, capsys):
    import imageio_ffmpeg
    from quadruped.animation import window
    *_, plain, _ = single
    out = tmp_path / "a.webm"
    code, stdout, err = cli(capsys, "animate", plain, "--from", "0.05", "-o", out)
    assert code == 0 and stdout.strip() == str(out), err
    r = subprocess.run([imageio_ffmpeg.get_ffmpeg_exe(), "-hide_banner", "-i", str(out), "-f", "null", "-"],
                       capture_output=True, text=True)
    assert "vp9" in r.stderr, r.stderr[-2000:]
    frames = int(r.stderr.rsplit("frame=", 1)[1].split()[0])
    motion = pd.read_parquet(plain / "motion.parquet")
    assert frames == len(window(motion, 0.05, None, 50)) >= 5


def test_animate_refuses_what_it_cannot_draw(single, grid, tmp_path, capsys):
    *_, plain, _ = single
    _, _, gout, _ = grid
    ids = [r["run_id"] for r in manifest(gout)["runs"]]
    out = tmp_path / "a.webm"
    code, _, err = cli(capsys, "animate", gout, "-o", out)
    assert code == 2 and "2 runs; choose one with --run ID" in err and all(i in err for i in ids), err
    code, _, err = cli(capsys, "animate", gout, "--run", ids[1][:6], "-o", out)
    assert code == 2 and f"run {ids[1]} recorded no motion" in err and "record.motion" in err, err
    code, _, err = cli(capsys, "animate", gout, "--run", "zz", "-o", out)
    assert code == 2 and "--run zz: is not a run of this study" in err and ids[0] in err, err
    code, _, err = cli(capsys, "animate", plain, "--from", "5", "-o", out)
    assert code == 2 and "--from 5: the run's motion spans 0 to 0.2 s" in err, err
    code, _, err = cli(capsys, "animate", plain, "--from", "0.1", "--to", "0.05", "-o", out)
    assert code == 2 and "--from must be before --to" in err, err
    code, _, err = cli(capsys, "animate", plain, "-o", tmp_path / "a.gif")
    assert code == 2 and "WebM" in err, err
    code, _, err = cli(capsys, "animate", tmp_path, "-o", out)
    assert code == 2 and "manifest.json" in err, err
    assert not out.exists()


def test_animate_picks_a_run_by_index_or_unique_prefix(grid):
    from quadruped.motion import pick_run
    _, _, gout, _ = grid
    ids = [r["run_id"] for r in manifest(gout)["runs"]]
    for ref in ("1", ids[1], ids[1][:8]):
        with pytest.raises(Exception, match=f"run {ids[1]} recorded no motion"):
            pick_run(gout, ref)

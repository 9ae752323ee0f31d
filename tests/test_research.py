"""research/ runs as its README says: every script the documentation cites has its command there,
each runs for a few steps (the README's own check, run as written), importing a script runs
nothing, and no script imports with ``*``."""
from __future__ import annotations

import ast
import os
import re
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

ROOT = Path(__file__).resolve().parent.parent
RESEARCH = ROOT / "research"
README = RESEARCH / "README.md"
#: research/compiled_twin/ moves into the product (body_numba/); it keeps its own README and checks
NOT_HERE = {"compiled_twin"}


def scripts() -> list[Path]:
    return sorted(p for p in RESEARCH.rglob("*.py") if not NOT_HERE & set(p.relative_to(RESEARCH).parts))


def smoke_block() -> str:
    text = README.read_text()
    head = text.index("## Check that everything runs")
    return re.search(r"```bash\n(.*?)```", text[head:], re.S).group(1)


def test_every_script_and_every_cited_command_is_in_the_readme():
    readme = README.read_text()
    block = smoke_block()
    for p in scripts():
        if p.name == "qlib.py":  # the instruments' library, imported by the others
            continue
        assert p.name in readme, f"{p.relative_to(ROOT)} has no command in research/README.md"
        assert p.name in block, f"{p.relative_to(ROOT)} is not run by the README's check"
    # every research script the docs name is one that exists, and the README gives its command
    cited = set()
    for doc in (ROOT / "docs").glob("*.md"):
        text = doc.read_text()
        cited |= set(re.findall(r"\b(\w+\.py)\b", text)) & {p.name for p in scripts()}
    assert {"rmap.py", "ramp.py", "fill_doc.py", "analyse.py", "compare_controllers.py"} <= cited
    for name in cited:
        assert name in readme, name
    assert "python -m compare_controllers" not in (ROOT / "docs" / "controllers.md").read_text()


def test_no_script_imports_star():
    for p in scripts():
        for node in ast.walk(ast.parse(p.read_text())):
            if isinstance(node, ast.ImportFrom):
                assert all(a.name != "*" for a in node.names), f"{p.relative_to(ROOT)}:{node.lineno}"


def test_importing_a_script_runs_nothing(tmp_path):
    """Each script imported (not run) in a fresh process writes nothing, prints nothing and starts no
    process: its work is behind ``if __name__ == "__main__"``."""
    out = tmp_path / "out"
    code = ("import importlib.util, sys\n"
            "for path in sys.argv[1:]:\n"
            "    sys.path.insert(0, str(__import__('pathlib').Path(path).parent))\n"
            "    spec = importlib.util.spec_from_file_location('m_' + str(abs(hash(path))), path)\n"
            "    spec.loader.exec_module(importlib.util.module_from_spec(spec))\n"
            "import glob\n"
            "kids = ''.join(open(f).read() for f in glob.glob('/proc/self/task/*/children')).split()\n"
            "assert not kids, kids\n")
    r = subprocess.run([sys.executable, "-c", code, *map(str, scripts())], cwd=tmp_path, capture_output=True,
                       text=True, timeout=300, env={**os.environ, "INVESTIGATION_OUT": str(out)})
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout == "" and r.stderr == "", (r.stdout[-500:], r.stderr[-500:])
    assert list(tmp_path.iterdir()) == []


@pytest.fixture(scope="module")
def smoke(tmp_path_factory):
    """The README's check, run as written (bash, from the repository root): its output folder."""
    out = tmp_path_factory.mktemp("research")
    env = {**os.environ, "INVESTIGATION_OUT": str(out),
           "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}",
           "MPLBACKEND": "Agg"}
    r = subprocess.run(["bash", "-euxo", "pipefail", "-c", smoke_block()], cwd=ROOT, env=env, capture_output=True,
                       text=True, timeout=1200)
    assert r.returncode == 0, r.stderr[-4000:]
    (out / "smoke.log").write_text(r.stdout + r.stderr)
    return out, r.stdout


def test_the_investigation_instruments_run_and_write_their_data(smoke):
    out, stdout = smoke
    d = out / "data"
    pairs = pd.read_csv(d / "rmap_smoke_pairs.csv")
    assert len(pairs) >= 1 and set(pairs["target"]) == {3.1}            # one released window, its landings
    ev = pd.read_parquet(d / "rmap_smoke_events.parquet")
    assert len(ev) >= 8 and ev["t"].max() <= 4.6
    for name in ("smoke_f", "smoke_beta"):
        ramp = pd.read_csv(d / f"ramp_{name}.csv")
        assert len(ramp) >= 5 and ramp["delta_13"].between(0, 6.3).all()
    f = pd.read_csv(d / "ramp_smoke_f.csv")
    assert f["f"].min() == pytest.approx(2.6) and 2.75 < f["f"].max() <= 2.8  # ramped from f0 to f1
    assert (d / "roll_smoke.json").is_file() and (d / "rmap_smoke_queued.json").is_file()  # runner.sh ran its job
    assert (d / "ground_inertia.json").is_file() and (d / "kappa0_table.json").is_file()
    summary = pd.read_csv(d / "summary.csv")
    assert set(summary["name"]) == {"smoke", "smoke_queued"}
    for p in ("figures/rmap_smoke.png", "figures/fig7_maps.png", "overview.png", "ramps.png"):
        assert (out / p).stat().st_size > 1000, p
    assert (d / "fine_map.csv").is_file() and (d / "support_analysis.csv").is_file()
    assert "| smoke_f |" in stdout  # ramp_table's row


def test_fill_doc_fills_the_tables_of_a_copy(smoke):
    out, _ = smoke
    doc = (out / "calibration.md").read_text()
    t2 = doc[doc.index("<!-- TABLE2 -->"):doc.index("<!-- /TABLE2 -->")]
    assert "| smoke |" in t2 and "| smoke_queued |" in t2
    t4 = doc[doc.index("<!-- TABLE4 -->"):doc.index("<!-- /TABLE4 -->")]
    assert "| smoke | 2.6 |" in t4
    assert "| smoke |" not in (ROOT / "docs" / "calibration.md").read_text()  # the real report is untouched


def test_the_beta_study_and_the_controller_comparison_run(smoke):
    out, stdout = smoke
    runs = pd.read_parquet(out / "beta" / "runs.parquet")
    assert len(runs) == 1 and runs.loc[0, "status"] == "ok"
    assert "runs in band" in stdout  # analyse.py's fit table was printed
    summary = pd.read_csv(out / "controllers" / "summary.csv")
    assert list(summary["controller"]) == ["PhaseResetCPG", "KuramotoCPG", "PyOpenLoopGait"]
    assert (summary["status"] == "ok").all()
    assert (out / "controllers" / "delta13.png").is_file()

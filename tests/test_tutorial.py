"""docs/writing-a-controller.md, run as written: every ```sh block in order, in a scratch copy of
examples/ and studies/; the table the tutorial shows must be the table its commands print."""
from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DOC = ROOT / "docs" / "writing-a-controller.md"


def _blocks(text: str) -> list[str]:
    return re.findall(r"```sh\n(.*?)```", text, re.S)


def _table(text: str) -> list[str]:
    return [l for l in text.splitlines() if l.startswith("| ")]


def test_the_tutorial_runs_as_written_and_shows_what_it_prints(tmp_path):
    text = DOC.read_text()
    blocks = _blocks(text)
    assert len(blocks) == 3 and "cosim fmu build --c" in blocks[1] and "compare.py" in blocks[2]
    for d in ("examples", "studies"):
        shutil.copytree(ROOT / d, tmp_path / d)
    env = dict(os.environ, PATH=os.pathsep.join([str(Path(sys.executable).parent), os.environ["PATH"]]))
    outputs = []
    for block in blocks:
        r = subprocess.run(["bash", "-euo", "pipefail", "-c", block], cwd=tmp_path, env=env, capture_output=True,
                           text=True, timeout=900)
        assert r.returncode == 0, (block, r.stdout[-2000:], r.stderr[-3000:])
        outputs.append(r.stdout)
    # both controllers conform, behaviour included
    assert outputs[0].count("=> conforms") == 1 and outputs[1].count("=> conforms") == 1
    assert not re.search(r"\sFAIL$", outputs[0] + outputs[1], re.M)
    printed = _table(outputs[2])
    assert len(printed) == 4  # header, three controllers
    assert printed == _table(text), "docs/writing-a-controller.md shows another table than its commands print"
    rows = [r.split("|")[1:-1] for r in printed[1:]]
    assert [r[1].strip() for r in rows] == ["PhaseResetCPG.fmu", "PyResetCPG.fmu", "CResetCPG.fmu"]
    assert all(r[2].strip() == "ok" for r in rows)
    d13 = [float(r[6]) for r in rows]
    assert all(abs(d - 3.1) < 0.15 for d in d13)  # each trots, near the paper's 3.1 rad

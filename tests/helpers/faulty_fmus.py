"""Test helper: real controller FMUs with a fault built in, made from the project's own C sources.

Each is PhaseResetCPG with one line of model.c changed (in a temporary copy of src/), built by the
product's build_fmu, so the fault lives in foreign native code exactly as a user's broken FMU would.
"""
from __future__ import annotations

import shutil
from pathlib import Path

from controllers.build import SRC, build_fmu

ANCHOR = "    t_now = cpg_elapsed(m);\n"


def _variant(tmp: Path, name: str, inject: str, anchor: str = ANCHOR) -> Path:
    src = tmp / f"src-{name}"
    shutil.copytree(SRC, src, dirs_exist_ok=True)
    model = src / "model.c"
    text = model.read_text()
    assert anchor in text, "model.c changed: update the fault injection anchor"
    model.write_text(text.replace(anchor, anchor + inject, 1))
    return build_fmu(tmp, name, source_dir=src)


def segfaulting(tmp: Path, at_s: float = 0.1, swing_height_at_least: float = 0.0) -> Path:
    """Dereferences NULL once t >= at_s, but only when swing_height >= the given value (so a grid
    over swing_height has crashing and healthy runs)."""
    return _variant(tmp, "Segfault", f"    if (t_now >= {at_s!r} && m->par.swing_height >= {swing_height_at_least!r}) "
                                     "{ volatile int *p = (volatile int *)0; *p = 1; }\n")


def nan_phases(tmp: Path, at_s: float = 0.0, swing_height_at_least: float = 0.0) -> Path:
    """Every phase output becomes NaN from t >= at_s on (the targets stay finite), when swing_height >=
    the given value."""
    anchor = "        m->out.phase[i] = wrap_2pi(m->st.phi[i]);\n"
    return _variant(tmp, "NanPhases", f"        if (cpg_elapsed(m) >= {at_s!r} && m->par.swing_height >= "
                                      f"{swing_height_at_least!r}) m->out.phase[i] = NAN;\n", anchor)


def nan_targets(tmp: Path, at_s: float = 0.2, swing_height_at_least: float = 0.0) -> Path:
    """The joint targets of limb 2 become NaN from t >= at_s on, when swing_height >= the given value."""
    anchor = "        m->out.phase[i] = wrap_2pi(m->st.phi[i]);\n"
    return _variant(tmp, "NanTargets", f"        if (i == 1 && cpg_elapsed(m) >= {at_s!r} && m->par.swing_height >= "
                                       f"{swing_height_at_least!r}) m->out.theta_ref[i][0] = NAN;\n", anchor)


def hanging(tmp: Path, at_s: float = 0.1, swing_height_at_least: float = 0.0) -> Path:
    """Never returns from fmi2DoStep once t >= at_s (an infinite loop in native code), when swing_height
    >= the given value."""
    return _variant(tmp, "Hang", f"    if (t_now >= {at_s!r} && m->par.swing_height >= {swing_height_at_least!r}) "
                                 "{ volatile int spin = 1; while (spin) { } }\n")

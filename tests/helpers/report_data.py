"""Quick studies run once per test session, for the report, browser and notebook tests."""
from __future__ import annotations

from pathlib import Path

STUDIES = Path(__file__).resolve().parents[2] / "studies"
_DONE: dict[str, Path] = {}


def quick_results(name: str, tmp_path_factory) -> Path:
    """The output folder of studies/NAME.toml's quick variant, run once per session (serially for a
    single run, on two workers otherwise). All of them share one parent folder (an index's input)."""
    if name not in _DONE:
        from quadruped.runs import run_study
        from quadruped.study import load_study
        if "root" not in _DONE:
            _DONE["root"] = tmp_path_factory.mktemp("quick_results")
        study = load_study(STUDIES / f"{name}.toml", quick=True)
        out = _DONE["root"] / name
        n = len(study.runs())
        run_study(study, out, progress=False, serial=n == 1, workers=None if n == 1 else 2)
        _DONE[name] = out
    return _DONE[name]

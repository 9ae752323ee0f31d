import os
import sys
from pathlib import Path

import pytest

# test-only helpers (mock units, FMU drivers, scripted contacts, faulty FMUs) live in tests/helpers;
# on PYTHONPATH too, so that the run processes cosim starts can import the mock units by name
HELPERS = str(Path(__file__).resolve().parent / "helpers")
sys.path.insert(0, HELPERS)
os.environ["PYTHONPATH"] = os.pathsep.join(p for p in (HELPERS, os.environ.get("PYTHONPATH", "")) if p)


@pytest.fixture(scope="session")
def cpg_fmu(tmp_path_factory):
    """Path of a freshly built PhaseResetCPG.fmu in a session tmp dir."""
    from controllers.build import build_fmu
    return build_fmu(tmp_path_factory.mktemp("cpg_fmu"))


STUDIES = Path(__file__).resolve().parent.parent / "studies"


def scheme_variant(study: Path, scheme: str, folder: Path) -> Path:
    """A copy of ``study`` whose quick variant steps with ``scheme`` (the study itself for the default)."""
    import tomllib

    import tomli_w
    if scheme == "gauss-seidel":
        return study
    data = tomllib.loads(study.read_text(encoding="utf-8"))
    data.setdefault("quick", {}).setdefault("study", {})["scheme"] = scheme
    dest = folder / f"{study.stem}.toml"
    dest.write_text(tomli_w.dumps(data), encoding="utf-8")
    return dest


@pytest.fixture(scope="session")
def quick_results(tmp_path_factory):
    """The quick variant of a study of studies/ run once per session and scheme (2 run processes):
    ``quick_results(name, scheme="gauss-seidel")`` -> the results folder."""
    from quadruped.runs import run_study
    from quadruped.study import load_study
    done: dict[tuple[str, str], Path] = {}

    def run(name: str, scheme: str = "gauss-seidel") -> Path:
        if (name, scheme) not in done:
            base = tmp_path_factory.mktemp(f"{name}-{scheme}")
            study = load_study(scheme_variant(STUDIES / f"{name}.toml", scheme, base), quick=True)
            assert study.runs()[0].scheme == scheme
            run_study(study, base / "out", progress=False, serial=False, workers=2)
            done[(name, scheme)] = base / "out"
        return done[(name, scheme)]
    return run

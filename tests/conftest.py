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

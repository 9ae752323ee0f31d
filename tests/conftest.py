
# --- cpg_component (issue 2): the PhaseResetCPG FMU, built once per test session ---
import pytest as _cpg_pytest


@_cpg_pytest.fixture(scope="session")
def cpg_fmu(tmp_path_factory):
    """Path of a freshly built PhaseResetCPG.fmu in a session tmp dir."""
    from cpg_component.build import build_fmu
    return build_fmu(tmp_path_factory.mktemp("cpg_fmu"))

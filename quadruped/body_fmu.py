"""Build the body as an FMU: `cosim fmu build --name QuadrupedBody` -> fmus/QuadrupedBody.fmu.

Why pythonfmu: the body *is* Exudyn (a C++ library driven from Python, with a numba force function);
re-implementing it in C for an FMU would make a second body to keep equal to the first. pythonfmu
wraps the very same BodyUnit, so the FMU and the in-process unit give the same numbers
(tests/test_body_fmu.py checks identical events). The price: the importing machine needs a Python
with exudyn, numba and numpy (docs/body.md); the FMU carries body_exudyn, cosim and the slave script.
Its linux64 binary is quadruped.pythonfmu_shim's, so that hosts that are not Python run it too: it uses the
Python of a Python host, else loads the one named by QUADRUPED_BODY_PYTHON, else the interpreter that
built the FMU (tests/test_body_fmu_c_host.py drives it from a plain C host).

The build completes pythonfmu's model description with what pythonfmu 0.7 cannot declare: every Real
variable's unit (with its UnitDefinitions), the outputs' InitialUnknowns, FMI's spelling of NaN start
values, and the fixed step (canHandleVariableCommunicationStepSize = false, DefaultExperiment
stepSize = 1e-4 s). The archive is byte-reproducible.
"""
from __future__ import annotations

import re
import tempfile
import zipfile
from pathlib import Path

NAME = "QuadrupedBody"
HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
#: the pythonfmu slave script (copied into the FMU's resources with the packages it imports)
SLAVE = ROOT / "body_exudyn" / "fmu_slave" / "quadruped_body.py"
PACKAGES = ("body_exudyn", "cosim")
#: the environment variable that names the python executable a non-Python host's process embeds
PYTHON_ENV_VAR = "QUADRUPED_BODY_PYTHON"

#: SI base-unit exponents of the body's units (FMI 2.0 BaseUnit)
BASE_UNITS: dict[str, dict[str, int]] = {
    "1": {}, "Hz": {"s": -1}, "N": {"kg": 1, "m": 1, "s": -2}, "N.m.s/rad": {"kg": 1, "m": 2, "s": -1, "rad": -1},
    "N.m/rad": {"kg": 1, "m": 2, "s": -2, "rad": -1}, "N.s/m": {"kg": 1, "s": -1}, "N/m": {"kg": 1, "s": -2},
    "kg": {"kg": 1}, "kg.m2": {"kg": 1, "m": 2}, "m": {"m": 1}, "m/s": {"m": 1, "s": -1},
    "m/s2": {"m": 1, "s": -2}, "rad": {"rad": 1}, "rad/s": {"rad": 1, "s": -1},
}


def body_units() -> dict[str, str]:
    from body_exudyn.unit import BodyUnit
    return {v.name: v.unit for v in BodyUnit("body").variables.values() if v.unit}


def body_real_starts() -> dict[str, float]:
    from body_exudyn.unit import BodyUnit
    from cosim.unit import VarType
    return {v.name: float(v.start) for v in BodyUnit("body").variables.values()
            if v.type is VarType.REAL and v.start is not None}


def _fix_description(xml: bytes) -> bytes:
    from controllers.build import complete_python_model_description
    xml = complete_python_model_description(xml, body_units(), BASE_UNITS)
    text = xml.decode("utf-8")
    starts = body_real_starts()

    def exact(m: re.Match) -> str:  # pythonfmu prints 16 digits; repr round-trips the unit's double
        v = starts.get(m.group(2))
        return m.group(0) if v is None else f"{m.group(1)}{'NaN' if v != v else repr(v)}{m.group(3)}"
    text = re.sub(r'(<ScalarVariable name="([^"]+)"[^>]*>\s*<Real[^>]*?start=")[^"]*(")', exact, text)
    text = re.sub(r'start="nan"', 'start="NaN"', text)  # xs:double spells it NaN
    return text.encode("utf-8")


def build_body_fmu(out_dir: str | Path, name: str = NAME) -> Path:
    from pythonfmu.builder import FmuBuilder
    from controllers.build import deterministic_guid, write_reproducible_zip
    from .pythonfmu_shim import wrap
    out = Path(out_dir) / f"{name}.fmu"
    with tempfile.TemporaryDirectory(prefix="bodyfmu_") as tmp:
        built = Path(FmuBuilder.build_FMU(SLAVE, dest=tmp, project_files=[ROOT / p for p in PACKAGES],
                                          canHandleVariableCommunicationStepSize=False))
        with zipfile.ZipFile(built) as z:
            members = {i.filename: z.read(i.filename) for i in z.infolist() if not i.is_dir()
                       and not i.filename.endswith((".pyc", ".nbi", ".nbc"))}
    members["modelDescription.xml"] = _fix_description(members["modelDescription.xml"])
    members = wrap(members, PYTHON_ENV_VAR)
    return write_reproducible_zip(deterministic_guid(members), out)


def sources() -> list[Path]:
    """What the body FMU is made from (for staleness)."""
    from .pythonfmu_shim import sources as shim_sources
    files = [SLAVE, Path(__file__).resolve(), *shim_sources()]
    for p in PACKAGES:
        files += sorted(f for f in (ROOT / p).rglob("*.py") if "__pycache__" not in f.parts)
    return files

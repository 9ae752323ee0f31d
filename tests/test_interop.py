"""Our files in other co-simulation engines (docs/interop.md): libcosim (libcosimpy) and Ecos (ecospy).

- The CPG FMU alone, 1 s at 0.1 ms with scripted contacts: every output after every step in each
  engine equals fmpy.simulate_fmu's, bit for bit.
- The trot SSP (`cosim export-ssp`: body FMU + CPG FMU, 1 s, scheme = "jacobi"), run as it is by each
  engine: the same landing steps per limb (from the CPG's landing counters) and every output of both
  units after every step equal to `cosim run` of the same file, within 1e-12.
- Gauss–Seidel: neither engine offers it (libcosim: fixed-step and ECCO; Ecos: fixed-step; all step
  every unit from the outputs of t_n), so there is nothing to compare with our default scheme.

Each engine runs in a child process (tests/helpers/engines.py); a test skips only when the engine's
package cannot be imported. The measurements go to results/interop.json, and the last test fails
when docs/interop.md's table is not the one they render (tests/helpers/interop_table.py)."""
from __future__ import annotations

import json
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import tomli_w

import engines
import interop_table
from quadruped.cli import main as cosim_main

ROOT = Path(__file__).resolve().parent.parent
H = 1e-4
STEPS = 10_000  # 1 s
ENGINES = ("libcosim", "ecos")
LANDINGS = [f"controller.landings_{i}" for i in range(1, 5)]
TOL = 1e-12
#: facts of the engines' APIs, not measurements (docs/interop.md says where they come from)
NO_GAUSS_SEIDEL = {
    "libcosim": "no Gauss–Seidel algorithm (fixed-step and ECCO; both step every unit from the outputs of t_n)",
    "ecos": "no Gauss–Seidel algorithm (fixed-step only; every unit steps from the outputs of t_n)",
}


def outputs(fmu: Path, unit: str) -> list[str]:
    from cosim.fmu_unit import read_fmu_description, variables_from_description
    return [f"{unit}.{v.name}" for v in variables_from_description(read_fmu_description(fmu)).values()
            if v.causality.value == "output"]


def landing_steps(values: np.ndarray, names: list[str], initial: np.ndarray | None = None) -> dict[int, list[int]]:
    """Per limb, the steps n (1-based: the value after step n) at which the CPG's landing counter
    rose; ``initial`` is the counters' value before step 1 (0 unless given)."""
    c = values[:, [names.index(n) for n in LANDINGS]]
    c = np.vstack([np.zeros((1, 4)) if initial is None else initial[None, :], c])
    return {i + 1: (np.nonzero(np.diff(c[:, i]) > 0)[0] + 1).tolist() for i in range(4)}


class Case:
    """One test's reference and each engine's measurement of it, computed once per module."""

    def __init__(self, key: str, run, reference: np.ndarray, names: list[str], ref_landings: dict, tol: float):
        self.key, self._run, self.reference, self.names = key, run, reference, names
        self.ref_landings, self.tol = ref_landings, tol
        self.records: dict[str, dict] = {}

    def measure(self, engine: str) -> dict:
        if engine not in self.records:
            self.records[engine] = self._measure(engine)
        return self.records[engine]

    def _measure(self, engine: str) -> dict:
        rec = {"test": self.key, "engine": engine, "engine_version": None, "result": "skipped",
               "max_abs_diff": None, "signals": len(self.names), "steps": STEPS, "landings": None,
               "landing_steps_equal": None, "note": ""}
        why = engines.unavailable(engine)
        if why:
            return {**rec, "note": why}
        rec["engine_version"] = f"{engines.PACKAGES[engine]} {engines.version(engine)}"
        try:
            values = self._run(engine)
        except engines.EngineFailed as e:
            return {**rec, "result": "fail", "note": str(e)}
        diff = np.abs(values - self.reference)
        worst = int(np.argmax(diff.max(axis=0)))
        rec.update(max_abs_diff=float(diff.max()), worst=self.names[worst],
                   worst_step=int(np.argmax(diff[:, worst])) + 1)
        lands = landing_steps(values, self.names)
        rec.update(landings=sum(map(len, self.ref_landings.values())), landing_steps_equal=lands == self.ref_landings,
                   engine_landings=lands)
        rec["result"] = "pass" if rec["max_abs_diff"] <= self.tol and rec["landing_steps_equal"] else "fail"
        return rec


def measured(case: Case, engine: str) -> dict:
    rec = case.measure(engine)
    if rec["result"] == "skipped":
        pytest.skip(rec["note"])
    assert rec["result"] != "fail" or rec["max_abs_diff"] is not None, rec["note"]
    return rec


# ---------------------------------------------------------------- the CPG FMU alone

@pytest.fixture(scope="module")
def cpg_case(cpg_fmu, tmp_path_factory) -> Case:
    from scenarios import virtual_ground_contacts
    work = tmp_path_factory.mktemp("interop_cpg")
    contacts, _ = virtual_ground_contacts(duration=STEPS * H, step_size=H)
    names = outputs(cpg_fmu, "controller")
    reference = engines.run("fmpy", "fmu", cpg_fmu, names, STEPS, H, work / "fmpy", contacts=contacts)
    return Case("cpg-alone", lambda e: engines.run(e, "fmu", cpg_fmu, names, STEPS, H, work / e, contacts=contacts),
                reference, names, landing_steps(reference, names), tol=0.0)


@pytest.mark.parametrize("engine", ENGINES)
def test_the_cpg_fmu_alone_is_bit_identical_to_fmpy(cpg_case, engine):
    rec = measured(cpg_case, engine)
    assert sum(map(len, cpg_case.ref_landings.values())) >= 8  # the scripted contacts do reset the phases
    assert rec["landing_steps_equal"], f"{engine}: {rec['engine_landings']} != fmpy's {cpg_case.ref_landings}"
    assert rec["max_abs_diff"] == 0.0, (f"{engine}: {rec['worst']} differs by {rec['max_abs_diff']:g} "
                                        f"(first at step {rec['worst_step']})")
    assert rec["result"] == "pass"


# ---------------------------------------------------------------- the trot SSP

@pytest.fixture(scope="module")
def trot(tmp_path_factory):
    """studies/trot.toml for 1 s under Jacobi, recording every output of both units every step,
    exported as SSP and run by `cosim run`."""
    from quadruped.builtins import resolve_builtin
    d = tmp_path_factory.mktemp("interop_trot")
    names = outputs(resolve_builtin("QuadrupedBody"), "body") + outputs(resolve_builtin("PhaseResetCPG"), "controller")
    study = tomllib.loads((ROOT / "studies" / "trot.toml").read_text(encoding="utf-8"))
    study.pop("quick", None)
    study["study"].update(duration_s=STEPS * H, scheme="jacobi")
    study["record"] = {"timeseries": names, "every_steps": 1}
    (d / "trot.toml").write_text(tomli_w.dumps(study), encoding="utf-8")
    ssp = d / "trot.ssp"
    assert cosim_main(["export-ssp", str(d / "trot.toml"), "-o", str(ssp)]) == 0
    assert cosim_main(["run", str(ssp), "--out", str(d / "ours"), "--no-progress"]) == 0
    ts = pd.read_parquet(d / "ours" / "timeseries.parquet")
    assert (np.round(ts["t"].to_numpy() / H) == np.arange(STEPS + 1)).all()
    return d, ssp, names, ts


@pytest.fixture(scope="module")
def trot_case(trot) -> Case:
    from quadruped.ssp import inspect_ssp
    d, ssp, names, ts = trot
    ours = ts[names].to_numpy(dtype=np.float64)
    ref_lands = landing_steps(ours[1:], names, initial=ours[0, [names.index(n) for n in LANDINGS]])
    (set_name,) = {ps.name for ps in inspect_ssp(ssp).parameter_sets}  # one name for the run's parameters
    return Case("trot-jacobi", lambda e: engines.run(e, "ssp", ssp, names, STEPS, H, d / e,
                                                     parameter_set=set_name if e == "ecos" else None),
                ours[1:], names, ref_lands, tol=TOL)


def test_our_jacobi_run_walks_and_its_counters_start_at_zero(trot, trot_case):
    _, _, names, ts = trot
    assert (ts[LANDINGS].iloc[0] == 0).all()
    lands = trot_case.ref_landings
    assert all(len(v) >= 2 for v in lands.values()), lands  # a 1 s trot: every foot lands at least twice


def test_our_events_under_jacobi_are_the_counters_landings(trot, trot_case):
    """events.parquet of the Jacobi run: one row per counter step, on that step, with that limb (the
    recorder reads the counters after every step; issue 20's Jacobi bug lost the first landing and
    shifted every label)."""
    d = trot[0]
    ev = pd.read_parquet(d / "ours" / "events.parquet")
    got = {limb: sorted(int(s) for s in ev.loc[ev["limb"] == limb, "step"]) for limb in (1, 2, 3, 4)}
    assert got == {k: list(v) for k, v in trot_case.ref_landings.items()}, (got, trot_case.ref_landings)
    assert (ev["step"] - ev["touchdown_step"] == 1).all()  # Jacobi: each reported one step after touchdown


@pytest.mark.parametrize("engine", ENGINES)
def test_the_trot_ssp_runs_as_it_is_and_lands_where_we_do(trot_case, engine):
    rec = measured(trot_case, engine)
    assert rec["landing_steps_equal"], f"{engine}: {rec['engine_landings']} != ours {trot_case.ref_landings}"
    assert rec["max_abs_diff"] <= TOL, (f"{engine}: {rec['worst']} differs by {rec['max_abs_diff']:g} "
                                        f"(first at step {rec['worst_step']})")


# ---------------------------------------------------------------- the docs table

def gauss_seidel_records(versions: dict[str, str]) -> list[dict]:
    return [{"test": "trot-gauss-seidel", "engine": e, "engine_version": versions[e], "result": "n/a",
             "max_abs_diff": None, "signals": None, "steps": None, "landings": None, "landing_steps_equal": None,
             "note": NO_GAUSS_SEIDEL[e]} for e in ENGINES]


def test_docs_interop_table_is_what_these_tests_measured(cpg_case, trot_case):
    records = [case.measure(e) for case in (cpg_case, trot_case) for e in ENGINES]
    skipped = [r for r in records if r["result"] == "skipped"]
    if skipped:
        pytest.skip("not every engine measured: " + "; ".join(r["note"] for r in skipped))
    records += gauss_seidel_records({r["engine"]: r["engine_version"] for r in records})
    interop_table.JSON.parent.mkdir(parents=True, exist_ok=True)
    keep = ("test", "engine", "engine_version", "result", "max_abs_diff", "signals", "steps", "landings",
            "landing_steps_equal", "note")
    clean = [{k: r[k] for k in keep} for r in records]
    interop_table.JSON.write_text(json.dumps({"records": clean}, indent=1) + "\n", encoding="utf-8")
    documented = interop_table.section(interop_table.DOC.read_text(encoding="utf-8"))
    assert documented is not None, f"{interop_table.DOC}: no generated table (markers missing)"
    assert documented == interop_table.render(clean), (
        f"{interop_table.DOC}'s table is not what the tests measured ({interop_table.JSON}); update it with "
        f"`python tests/helpers/interop_table.py {interop_table.JSON}`")

"""The layout (docs/architecture.md): a core that knows no application, units named in studies, a
third unit inserted by a study file alone, the return map through the contract's clamp feature."""
from __future__ import annotations

import ast
import io
import math
import shutil
import tokenize
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import tomli_w

from quadruped.cli import main as cosim_main
from quadruped.runs import run_study
from quadruped.study import load_study

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("cosim", "quadruped", "body_exudyn", "body_numba", "controllers")
#: the dependency rule: who may import whom (the twin body builds on the Exudyn body's contract and
#: kernels; nothing imports the twin, a study names it)
ALLOWED = {"cosim": set(), "body_exudyn": {"cosim"}, "body_numba": {"cosim", "body_exudyn"}, "controllers": set(),
           "quadruped": {"cosim", "controllers", "body_exudyn"}}


def package_imports() -> dict[str, set[str]]:
    out = {p: set() for p in PACKAGES}
    for pkg in PACKAGES:
        for f in (ROOT / pkg).rglob("*.py"):
            for node in ast.walk(ast.parse(f.read_text())):
                if isinstance(node, ast.Import):
                    names = [a.name for a in node.names]
                elif isinstance(node, ast.ImportFrom) and not node.level:
                    names = [node.module or ""]
                else:
                    continue
                out[pkg] |= {n.split(".")[0] for n in names if n.split(".")[0] in PACKAGES} - {pkg}
    return out


def test_package_imports_follow_the_dependency_rule_and_have_no_cycle():
    imports = package_imports()
    for pkg, deps in imports.items():
        assert deps <= ALLOWED[pkg], (pkg, deps - ALLOWED[pkg])
    # no cycle: a topological order exists
    left = dict(imports)
    while left:
        free = [p for p, d in left.items() if not d & set(left)]
        assert free, f"import cycle among {sorted(left)}"
        for p in free:
            del left[p]
    # the body is named by the default system file, not imported by the application's code paths
    assert 'type = "body_exudyn:BodyUnit"' in (ROOT / "quadruped" / "system.toml").read_text()


def project_modules() -> dict[str, Path]:
    """Every module of the packages by dotted name (a package by its own name, for its __init__.py)."""
    out = {}
    for pkg in PACKAGES:
        for f in (ROOT / pkg).rglob("*.py"):
            parts = list(f.relative_to(ROOT).with_suffix("").parts)
            out[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = f
    return out


def module_imports(modules: dict[str, Path]) -> dict[str, set[str]]:
    """module -> the project modules it imports, anywhere in its code (function-local imports too).
    ``from P import N`` is an import of module P.N when N is one, else of P; importing P.N does not
    count as importing its parent package P (Python runs P's __init__ first, but P is no dependency)."""
    graph = {m: set() for m in modules}
    for m, f in modules.items():
        package = m.split(".") if f.name == "__init__.py" else m.split(".")[:-1]
        for node in ast.walk(ast.parse(f.read_text())):
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = ".".join(package[:len(package) - node.level + 1] + [node.module or ""]) if node.level \
                    else node.module or ""
                base = base.strip(".")
                targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in modules else base for a in node.names]
            else:
                continue
            for t in targets:
                while t and t not in modules:  # e.g. `import cosim.unit` names the module cosim.unit
                    t = t.rpartition(".")[0]
                if t and t != m:
                    graph[m].add(t)
    return graph


def strongly_connected(graph: dict[str, set[str]]) -> list[list[str]]:
    """Tarjan's strongly connected components of more than one module (the import cycles)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_no_module_imports_itself_through_others():
    """No import cycle between modules, counting every import in a module's code (function-local ones
    too): each module can be read, tested and changed with only the ones below it in mind."""
    modules = project_modules()
    graph = module_imports(modules)
    assert len(modules) > 60 and sum(map(len, graph.values())) > 150  # the graph is the project's
    assert "quadruped.study.load" in graph["quadruped.identify.evaluations"]  # relative imports resolved
    assert "cosim.errors" in graph["cosim.fmu_cache"]
    assert strongly_connected(graph) == []
    # the check finds a cycle where there is one, however long, and only that
    assert strongly_connected({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


#: what the core must not name in its code (its comments and docstrings may, to explain)
APPLICATION_NAMES = ("quadruped", "exudyn", "body_exudyn", "controllers")


def code_tokens(path: Path) -> list[tuple[int, str]]:
    """(line, text) of every name and string literal of a module's code: comments and docstrings left out."""
    src = path.read_text()
    docs = set()
    for node in ast.walk(ast.parse(src)):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)) and node.body:
            first = node.body[0]
            if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant) \
                    and isinstance(first.value.value, str):
                docs.add((first.lineno, first.col_offset))
    return [(t.start[0], t.string) for t in tokenize.generate_tokens(io.StringIO(src).readline)
            if t.type in (tokenize.NAME, tokenize.STRING) and t.start not in docs]


def application_names(path: Path) -> list[str]:
    return [f"{path.name}:{line}: {text[:60]}" for line, text in code_tokens(path)
            if any(n in text.lower() for n in APPLICATION_NAMES)]


def test_the_core_names_no_application_in_its_code(tmp_path):
    """The core takes what it records of an application (package names, versions) from the caller:
    none of the application's names appears in cosim/'s code."""
    found = [hit for f in sorted((ROOT / "cosim").rglob("*.py")) for hit in application_names(f)]
    assert not found, found
    # the scan tells code from prose: a name in a string or an identifier is found, one in a comment or
    # a docstring is not
    probe = tmp_path / "probe.py"
    probe.write_text('"""The quadruped\'s core."""\n# exudyn\ndef f():\n    """controllers"""\n'
                     '    return "exudyn", quadruped_x\n')
    assert application_names(probe) == ["probe.py:5: \"exudyn\"", "probe.py:5: quadruped_x"]


@pytest.fixture(scope="module")
def delay_fmu(tmp_path_factory):
    d = tmp_path_factory.mktemp("delay")
    assert cosim_main(["fmu", "build", "--pythonfmu", str(ROOT / "examples" / "contact_delay.py"), "--out", str(d)]) == 0
    return d / "ContactDelay.fmu"


DELAY_STEPS = 20


def delay_study(path: Path, fmu: Path, delay_steps=DELAY_STEPS, order=("body", "delay", "controller")) -> Path:
    path.write_text(tomli_w.dumps({
        "study": {"name": "third-unit", "duration_s": 2.0, **({"order": list(order)} if order else {})},
        "units": {"delay": {"fmu": str(fmu), "parameters": {"delay_steps": delay_steps}}},
        "connections": [{"from": "body.contact_{i}", "to": "delay.contact_in_{i}", "limbs": [1, 2, 3, 4]},
                        {"from": "delay.contact_out_{i}", "to": "controller.contact_{i}", "limbs": [1, 2, 3, 4]}],
        "controller": {"parameters": {"ramp_time": 0.5}}, "body": {"parameters": {"f": 2.6}},
        "initial": {"delta_13": 3.1},
        "record": {"every_steps": 1, "timeseries": [f"body.contact_{i}" for i in range(1, 5)]}}))
    return path


def test_a_third_unit_between_body_and_controller_runs_from_the_study_file_alone(tmp_path, delay_fmu, capsys):
    """A sensor-latency FMU on the contact flags: every landing the controller resets on comes exactly
    delay_steps after the body's contact rose."""
    p = delay_study(tmp_path / "delay.toml", delay_fmu)
    assert cosim_main(["validate", str(p)]) == 0, capsys.readouterr().err
    store = run_study(load_study(p), tmp_path / "o", progress=False)
    runs, ev, ts = store.read("runs"), store.read("events"), store.read("timeseries")
    assert runs.loc[0, "status"] == "ok", runs.loc[0, "reason"]
    assert runs.loc[0, "delay.delay_steps"] == DELAY_STEPS
    c = ts[[f"body.contact_{i}" for i in range(1, 5)]].to_numpy()
    assert len(ev) >= 12
    for _, e in ev.iterrows():
        k, i = int(e["step"]), int(e["limb"])
        assert c[k - DELAY_STEPS, i - 1] == 1 and c[k - DELAY_STEPS - 1, i - 1] == 0, (k, i)
    # without the unit, the same study's landings follow the contacts without delay
    q = tmp_path / "none.toml"
    q.write_text(tomli_w.dumps({"study": {"name": "none", "duration_s": 2.0},
                                "controller": {"parameters": {"ramp_time": 0.5}}, "body": {"parameters": {"f": 2.6}},
                                "initial": {"delta_13": 3.1},
                                "record": {"every_steps": 1, "timeseries": ["body.contact_1"]}}))
    ev0 = run_study(load_study(q), tmp_path / "o0", progress=False).read("events")
    ts0 = run_study(load_study(q), tmp_path / "o0", progress=False).read("timeseries")
    e1 = ev0[ev0["limb"] == 1]
    c0 = ts0["body.contact_1"].to_numpy()
    assert all(c0[int(k)] == 1 and c0[int(k) - 1] == 0 for k in e1["step"])


def test_a_study_that_adds_a_unit_must_give_the_order(tmp_path, delay_fmu, capsys):
    p = delay_study(tmp_path / "d.toml", delay_fmu, order=None)
    assert cosim_main(["validate", str(p)]) == 2
    err = capsys.readouterr().err
    assert "study.order" in err and "delay" in err


def test_the_quick_fig7_study_runs_with_kuramoto_through_the_clamp_feature(tmp_path):
    """Clamp-and-release through the contract's clamp parameters: with KuramotoCPG (all-pairs
    coupling to the walk, Δ*13 = π/2) every released Δ13 contracts to π/2 (a single stable fixed
    point), which the phase-resetting CPG does not do."""
    src = (ROOT / "studies" / "fig7_return_maps.toml").read_text()
    assert "[controller.parameters]" in src
    p = tmp_path / "fig7_kuramoto.toml"
    p.write_text(src.replace("[controller.parameters]", '[controller]\nfmu = "builtin:KuramotoCPG"\n\n'
                                                        "[controller.parameters]", 1))
    store = run_study(load_study(p, quick=True), tmp_path / "o", progress=False)
    runs = store.read("runs")
    assert (runs["status"] == "ok").all(), runs["reason"].tolist()
    from quadruped import hysteresis
    pairs = hysteresis.return_map_pairs(store.read("events"), runs, "body.f")
    assert len(pairs) >= 10
    err = np.abs(((pairs["y"] - math.pi / 2 + math.pi) % (2 * math.pi)) - math.pi)
    err0 = np.abs(((pairs["x"] - math.pi / 2 + math.pi) % (2 * math.pi)) - math.pi)
    first = pairs["n"] == 0
    assert (err0[first] > 0.1).all()          # released away from π/2 ...
    assert (err[first] < 0.5 * err0[first]).all() and err[~first].max() < 1e-3  # ... and drawn to it


def test_a_return_map_needs_the_clamp_feature(tmp_path, capsys):
    src = (ROOT / "studies" / "fig7_return_maps.toml").read_text()
    p = tmp_path / "fig7_open_loop.toml"
    p.write_text(src.replace("[controller.parameters]", '[controller]\nfmu = "builtin:PyOpenLoopGait"\n\n'
                                                        "[controller.parameters]", 1))
    assert cosim_main(["validate", str(p), "--quick"]) == 2
    err = capsys.readouterr().err
    assert "clamp_gain" in err and "feature 'clamp'" in err and str(p) in err

"""examples/analysis.ipynb runs top to bottom against a quick study's results (nbclient): it joins
events with runs, reproduces the scorecard's Δ13 rows with plain pandas and draws a figure."""
import os
import re
from pathlib import Path

import pytest

from report_data import quick_results

nbformat = pytest.importorskip("nbformat", reason="nbformat is a test dependency (pip install -e '.[test]')")
nbclient = pytest.importorskip("nbclient", reason="nbclient is a test dependency (pip install -e '.[test]')")
pytest.importorskip("ipykernel", reason="ipykernel is a test dependency (pip install -e '.[test]')")

NOTEBOOK = Path(__file__).resolve().parent.parent / "examples" / "analysis.ipynb"


def test_analysis_notebook_runs_on_quick_results(tmp_path_factory, monkeypatch):
    results = quick_results("trot", tmp_path_factory)
    monkeypatch.setenv("COSIM_RESULTS", str(results))       # the kernel inherits the environment
    nb = nbformat.read(NOTEBOOK, as_version=4)
    assert not any(c.get("outputs") for c in nb.cells if c.cell_type == "code"), "commit the notebook without outputs"
    client = nbclient.NotebookClient(nb, timeout=300, kernel_name="python3",
                                     resources={"metadata": {"path": str(NOTEBOOK.parent.parent)}})
    client.execute()
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    text = "".join(o.get("text", "") for o in outputs if o.output_type == "stream")
    assert "trot (single, quick)" in text
    assert "scorecard reproduced:" in text
    assert re.search(r"Trot Δ13 (within tolerance|outside|unsettled|not measured)", text), text
    assert any("image/png" in o.get("data", {}) for o in outputs if o.output_type == "display_data")
    tables = [o["data"]["text/html"] for o in outputs if o.output_type == "execute_result" and "text/html" in o["data"]]
    assert any("within tolerance" in t or "unsettled" in t for t in tables)
    assert os.environ["COSIM_RESULTS"] == str(results)

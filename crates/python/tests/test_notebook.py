"""The notebook `examples/tour.ipynb` runs top to bottom (nbclient), and shows the warning."""

from __future__ import annotations

import pytest

from conftest import ROOT

NOTEBOOK = ROOT / "crates" / "python" / "examples" / "tour.ipynb"


def test_the_tour_notebook_runs_and_shows_its_warning(tmp_path):
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    pytest.importorskip("ipykernel")
    pytest.importorskip("pandas")
    notebook = nbformat.read(NOTEBOOK, as_version=4)
    # From a folder of its own: the scenes are found by tddob.scene, not by the working folder.
    nbclient.NotebookClient(notebook, timeout=600, kernel_name="python3",
                            resources={"metadata": {"path": str(tmp_path)}}).execute()
    outputs = [o for cell in notebook.cells if cell.cell_type == "code" for o in cell.outputs]
    shown = "".join(o.get("text", "") for o in outputs if o.get("name") == "stderr")
    assert "TddobWarning: controller: the analysis predicts an unstable loop" in shown
    assert not [o for o in outputs if o.output_type == "error"]

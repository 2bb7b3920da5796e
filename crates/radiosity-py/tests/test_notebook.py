"""The worked notebook runs from top to bottom (its own asserts check what it shows)."""

from pathlib import Path

from conftest import need

NOTEBOOK = Path(__file__).resolve().parents[1] / "examples" / "cornell-box.ipynb"


def test_the_cornell_box_notebook_runs(tmp_path):
    nbformat = need("nbformat")
    nbclient = need("nbclient")
    need("matplotlib")
    need("ipykernel")
    nb = nbformat.read(NOTEBOOK, as_version=4)
    client = nbclient.NotebookClient(nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}})
    client.execute()
    outputs = [o for cell in nb.cells if cell.cell_type == "code" for o in cell.get("outputs", [])]
    assert not [o for o in outputs if o.get("output_type") == "error"]
    images = [o for o in outputs if "image/png" in o.get("data", {})]
    assert len(images) >= 2, "the notebook should draw the bounce images and the heat map"

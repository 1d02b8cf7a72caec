"""Notebooks are executed so that they cannot rot."""

import os

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")

NB_DIR = os.path.join(os.path.dirname(__file__), "..", "notebooks")


#: The notebooks that take over 30 s each run in the slow set (CI runs it), to keep the default run in budget.
SLOW_NOTEBOOKS = {"analysis.ipynb", "walls.ipynb", "robustness.ipynb"}


@pytest.mark.parametrize("name", [pytest.param(n, marks=pytest.mark.slow) if n in SLOW_NOTEBOOKS else n
                                  for n in sorted(n for n in os.listdir(NB_DIR) if n.endswith(".ipynb"))])
def test_notebook_runs(name, tmp_path):
    nb = nbformat.read(os.path.join(NB_DIR, name), as_version=4)
    client = nbclient.NotebookClient(
        nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}
    )
    client.execute()
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []) if o.output_type == "error"]
    assert not errors

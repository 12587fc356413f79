"""The notebooks under diagrams/notebooks execute top to bottom (so they cannot rot)."""

import base64
import os
import re
from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

ROOT = Path(__file__).resolve().parents[2]
NOTEBOOKS = sorted((ROOT / "diagrams" / "notebooks").glob("*.ipynb"))
CELL_TIMEOUT_S = 600  # a hang guard, not a performance limit
WRITTEN = {"cartpole_sdf": ("cart_pole_sdf_runs.html",)}
"""Files a notebook writes into its working directory (the animations: checked for frames)."""


def test_there_are_notebooks():
    assert NOTEBOOKS


@pytest.mark.slow
@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_executes(path, tmp_path, monkeypatch):
    # The kernel imports this checkout's packages, not whichever one is pip-installed.
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join(
        p for p in (str(ROOT), os.environ.get("PYTHONPATH", "")) if p))
    notebook = nbformat.read(path, as_version=4)
    client = NotebookClient(notebook, timeout=CELL_TIMEOUT_S, kernel_name="python3",
                            resources={"metadata": {"path": str(tmp_path)}})
    client.execute()
    errors = [output for cell in notebook.cells if cell.cell_type == "code"
              for output in cell.get("outputs", []) if output.get("output_type") == "error"]
    assert not errors
    for name in WRITTEN.get(path.stem, ()):
        page = (tmp_path / name).read_text()
        blobs = re.findall(r"data:application/octet-binary;base64,([A-Za-z0-9+/=]+)", page)
        assert any(b"set_animation" in base64.b64decode(blob) for blob in blobs)


def test_the_cart_pole_notebook_is_among_them():
    assert "cartpole_sdf" in [p.stem for p in NOTEBOOKS]

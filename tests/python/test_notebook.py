"""examples/quick-wet.ipynb executed (Debian's python3-nbclient) with its parameters shortened, so
that it cannot go stale: every cell runs, its own check of the arrays against timeseries.csv
included, and it leaves the run folder and pictures it promises."""

import os

import nbformat
from nbclient import NotebookClient

from conftest import small_wet


def test_the_example_notebook_runs(tmp_path, repo):
    notebook = nbformat.read(repo / "examples" / "quick-wet.ipynb", as_version=4)
    (parameters,) = [c for c in notebook.cells if "parameters" in c.metadata.get("tags", [])]
    overrides = [o for o in small_wet() if not o.startswith(("run.rotations", "output.picture"))]
    parameters.source = (f"CONFIG = {str(repo / 'examples' / 'quick-wet.toml')!r}\n"
                         f"OUTDIR = {str(tmp_path / 'nb')!r}\n"
                         f"ROTATIONS = 0.006\n"
                         f"SET = {overrides!r}\n")
    os.environ["PYDEVD_DISABLE_FILE_VALIDATION"] = "1"  # the kernel's debugger notes
    NotebookClient(notebook, timeout=300, kernel_name="python3",
                   resources={"metadata": {"path": str(tmp_path)}}).execute()
    errors = [o for c in notebook.cells if c.cell_type == "code" for o in c.get("outputs", [])
              if o.output_type == "error"]
    assert not errors
    images = [o for c in notebook.cells if c.cell_type == "code" for o in c.get("outputs", [])
              if "image/png" in o.get("data", {})]
    assert len(images) >= 4  # growth, shape, the 3-D picture, the cross-section
    for name in ("timeseries.csv", "summary.json", "drum_3d.png", "cross_section.png",
                 "particles.pvd"):
        assert (tmp_path / "nb" / name).is_file(), name

"""Every notebook runs top to bottom, and is stored with its outputs stripped."""

import pathlib

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")

ROOT = pathlib.Path(__file__).resolve().parent.parent
NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))
#: Run first in the kernel: ``import trilayer`` means this checkout (as the root conftest.py does
#: for pytest), never a stale installed copy.
CHECKOUT = (f"import sys, types; _t = types.ModuleType('trilayer'); _t.__path__ = [{str(ROOT)!r}]; "
            "_t.__file__ = None; sys.modules['trilayer'] = _t")


def test_there_are_notebooks():
    assert any(p.name == "closed_forms.ipynb" for p in NOTEBOOKS)


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.name for p in NOTEBOOKS])
def test_notebook_is_stored_without_outputs(path):
    notebook = nbformat.read(path, as_version=4)
    for cell in notebook.cells:
        if cell.cell_type == "code":
            assert not cell.outputs and cell.execution_count is None, f"{path.name}: strip the outputs"


#: Notebooks that read the suite's designs instead of designing again: environment variable and
#: the fixture of tests/conftest.py that writes the file it names.
USES_DESIGN = {"qft_actuator.ipynb": ("TRILAYER_DESIGN_JSON", "saved_design"),
               "qft_gallery.ipynb": ("TRILAYER_GALLERY_JSON", "saved_gallery")}


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.name for p in NOTEBOOKS])
def test_notebook_executes(path, monkeypatch, request):
    monkeypatch.setenv("MPLBACKEND", "Agg")
    if path.name in USES_DESIGN:
        variable, fixture = USES_DESIGN[path.name]
        monkeypatch.setenv(variable, str(request.getfixturevalue(fixture)))
    notebook = nbformat.read(path, as_version=4)
    notebook.cells.insert(0, nbformat.v4.new_code_cell(CHECKOUT))
    client = nbclient.NotebookClient(notebook, timeout=600, kernel_name="python3",
                                     resources={"metadata": {"path": str(path.parent)}})
    client.execute()
    errors = [o for c in notebook.cells if c.cell_type == "code" for o in c.outputs if o.output_type == "error"]
    assert not errors

"""Executed notebooks as HTML pages of the report: outputs embedded, the .ipynb left stripped."""

import pathlib

import pytest

nbformat = pytest.importorskip("nbformat")
pytest.importorskip("nbclient")
pytest.importorskip("nbconvert")

from trilayer.runtime.report import notebooks as nb  # noqa: E402
from trilayer.runtime.report.html import Report  # noqa: E402


def test_render_executes_embeds_figures_and_keeps_the_file(tmp_path):
    notebook = nbformat.v4.new_notebook()
    notebook.cells = [nbformat.v4.new_markdown_cell("# A tiny notebook"),
                      nbformat.v4.new_code_cell("from matplotlib.figure import Figure\n"
                                                "fig = Figure(); fig.subplots().plot([0, 1], [1, 0]); fig"),
                      nbformat.v4.new_code_cell("import trilayer.runtime; print(6 * 7)")]
    path = tmp_path / "tiny.ipynb"
    nbformat.write(notebook, path)
    before = path.read_bytes()
    (page,) = nb.render(tmp_path)
    assert page.name == "tiny" and page.title == "A tiny notebook"
    assert "data:image/png;base64," in page.html  # the Figure object became an image
    assert "42" in page.html and "_t.__path__" not in page.html  # ran; the package cell is gone
    assert path.read_bytes() == before  # git keeps the notebooks stripped
    report = Report("r")
    nb.notebooks_section(report, [page])
    out = report.write(tmp_path / "report")
    assert (out / "notebooks" / "tiny.html").read_text(encoding="utf-8") == page.html
    assert "href='notebooks/tiny.html'" in (out / "report.html").read_text(encoding="utf-8")


def test_bad_folder_and_names(tmp_path):
    with pytest.raises(ValueError, match="no notebooks"):
        nb.render(tmp_path)
    nbformat.write(nbformat.v4.new_notebook(), tmp_path / "a.ipynb")
    with pytest.raises(ValueError, match="names"):
        nb.render(tmp_path, names=["b"])
    assert nb.default_folder() == pathlib.Path(__file__).resolve().parent.parent / "notebooks"

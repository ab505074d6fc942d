"""The project's notebooks, executed now and rendered as self-contained HTML for the report.

The notebooks are stored without outputs (git keeps them stripped; a test enforces it), so a
reader of the repository never sees their figures. :func:`render` executes each notebook in a
fresh kernel (nbclient) on a copy in memory - the ``.ipynb`` files are never written - and turns
the executed copy into one HTML page with its figures embedded (nbconvert's HTML exporter).
``trilayer reproduce --notebooks`` puts the pages into the report folder (``notebooks/*.html``)
and links them from ``report.html``.

Opt-in, because it costs: the notebooks recompute their own designs (tens of CPU seconds).
Needs the ``notebooks`` extra (nbclient, nbformat, ipykernel, nbconvert).
"""

from __future__ import annotations

import os
import pathlib
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from trilayer.runtime.report.html import Report

__all__ = ["NotebookPage", "default_folder", "render", "notebooks_section"]


@dataclass(frozen=True)
class NotebookPage:
    """One executed notebook as HTML.

    Parameters
    ----------
    name : str
        the notebook's file stem (the page is ``notebooks/<name>.html``).
    title : str
        its first heading (or the name).
    html : str
        the self-contained page.
    seconds : float
        wall-clock seconds of execution and conversion (the kernel is another process, so
        this process's CPU time would leave the notebook's own work out).
    """

    name: str
    title: str
    html: str
    seconds: float


def default_folder() -> pathlib.Path:
    """The ``notebooks/`` folder of the source checkout the running package comes from.

    Returns
    -------
    pathlib.Path
        it may not exist (an installed package ships no notebooks).
    """
    import trilayer.runtime

    return pathlib.Path(trilayer.runtime.__file__).resolve().parent.parent / "notebooks"


def _title(notebook: object, fallback: str) -> str:
    for cell in notebook.cells:
        if cell.cell_type == "markdown":
            for line in cell.source.splitlines():
                if line.startswith("#"):
                    return line.lstrip("#").strip()
    return fallback


def _package_cell(nbformat: object) -> object:
    """A first cell making ``import trilayer`` the package this process runs (a checkout or an
    installed copy), so the notebooks never pick up another one."""
    import trilayer

    path = [str(pathlib.Path(p)) for p in trilayer.__path__]
    source = (f"import sys, types; _t = types.ModuleType('trilayer'); _t.__path__ = {path!r}; "
              "_t.__file__ = None; sys.modules.setdefault('trilayer', _t); "
              "get_ipython().run_line_magic('matplotlib', 'inline')")  # Figure objects as images
    return nbformat.v4.new_code_cell(source)


def render(folder: str | os.PathLike | None = None, names: Sequence[str] | None = None,
           timeout: float = 600.0, progress: Callable[[str], None] | None = None) -> list[NotebookPage]:
    """Execute every notebook of ``folder`` and render it as HTML (the files are not changed).

    Parameters
    ----------
    folder : str or os.PathLike, optional
        folder of ``*.ipynb`` files (default :func:`default_folder`).
    names : sequence of str, optional
        only these notebooks (file stems), in this order; default all, sorted.
    timeout : float
        seconds a cell may run.
    progress : callable, optional
        called with one line per notebook.

    Returns
    -------
    list of NotebookPage

    Raises
    ------
    ValueError
        if the folder holds no notebooks or a name is not among them, or a notebook raises.
    ModuleNotFoundError
        if the ``notebooks`` extra is not installed.
    """
    import nbclient
    import nbconvert
    import nbformat

    root = default_folder() if folder is None else pathlib.Path(folder)
    paths = {p.stem: p for p in sorted(root.glob("*.ipynb"))}
    if not paths:
        raise ValueError(f"folder: no notebooks (*.ipynb) in {root}; the notebooks ship with the "
                         "source checkout, not with an installed package")
    chosen = list(paths) if names is None else list(names)
    missing = [n for n in chosen if n not in paths]
    if missing:
        raise ValueError(f"names: {missing} are not notebooks of {root} (have {sorted(paths)})")
    exporter = nbconvert.HTMLExporter()  # outputs' images are embedded as data URIs
    pages = []
    for name in chosen:
        w0 = time.perf_counter()
        if progress is not None:
            progress(f"notebook {name}")
        notebook = nbformat.read(paths[name], as_version=4)
        notebook.cells.insert(0, _package_cell(nbformat))
        # the inline backend: figures become image outputs (Agg would leave "<Figure ...>" texts)
        env = dict(os.environ, MPLBACKEND="module://matplotlib_inline.backend_inline")
        client = nbclient.NotebookClient(notebook, timeout=timeout, kernel_name="python3",
                                         resources={"metadata": {"path": str(root)}})
        old = os.environ.get("MPLBACKEND")
        os.environ["MPLBACKEND"] = env["MPLBACKEND"]
        try:
            client.execute()
        except nbclient.exceptions.CellExecutionError as error:
            raise ValueError(f"notebook {name}: a cell failed: {str(error).splitlines()[0]}") from None
        finally:
            if old is None:
                os.environ.pop("MPLBACKEND", None)
            else:
                os.environ["MPLBACKEND"] = old
        notebook.cells.pop(0)  # the package cell is not part of the notebook
        body, _ = exporter.from_notebook_node(notebook)
        pages.append(NotebookPage(name, _title(notebook, name), body, time.perf_counter() - w0))
    return pages


def notebooks_section(report: "Report", pages: Sequence[NotebookPage]) -> None:
    """A report section linking every executed notebook, each attached as ``notebooks/<name>.html``.

    Parameters
    ----------
    report : Report
    pages : sequence of NotebookPage
        from :func:`render`.
    """
    report.heading("Notebooks, executed")
    report.text("The project's notebooks, executed by this run in a fresh kernel and rendered with "
                "their outputs (the repository keeps them without outputs). Each opens as its own "
                "page from this folder.")
    for page in pages:
        report.attach(f"notebooks/{page.name}.html", page.html)
    report.links([(f"notebooks/{page.name}.html", f"{page.title} ({page.name}.ipynb, "
                   f"{page.seconds:.0f} s)") for page in pages])

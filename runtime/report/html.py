"""A self-contained report: HTML with embedded figures, PNG figures, CSV tables and JSON files.

A :class:`Report` collects sections (text, tables, figures) and JSON documents in memory, and
:meth:`Report.write` puts them into a folder whole or not at all (:mod:`trilayer.runtime.atomic`),
so a failed run never leaves a half-written report nor touches an earlier one.

Layout of the folder::

    report.html          one file, figures embedded as base64 PNG, opens in any browser
    figures/<name>.png
    tables/<name>.csv
    <name>.json          e.g. errata.json, design.json
"""

from __future__ import annotations

import base64
import csv
import html
import io
import json
import math
import os
import pathlib
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy

from trilayer.runtime.atomic import write_folder

__all__ = ['Table', 'figure_png', 'significant', 'Report']

_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")


def _check_name(kind: str, name: str) -> str:
    if not isinstance(name, str) or not _NAME.match(name):
        raise ValueError(f"{kind} name must be a plain file name (letters, digits, '_', '-', '.'), got {name!r}")
    return name


@dataclass(frozen=True)
class Table:
    """A table: a name (the CSV file), a caption, column names, rows of values, and per column
    a unit and a readable heading.

    The CSV header of a column is its name followed by its unit in parentheses (``"printed
    (Hz)"``); the HTML heading is its readable label (default: the name with spaces for
    underscores) followed by the unit.
    """

    name: str
    caption: str
    columns: tuple[str, ...]
    rows: tuple[tuple[Any, ...], ...]
    units: Mapping[str, str] = field(default_factory=dict)
    labels: Mapping[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        _check_name("table", self.name)
        for i, row in enumerate(self.rows):
            if len(row) != len(self.columns):
                raise ValueError(f"table {self.name!r}: row {i} has {len(row)} values, expected "
                                 f"{len(self.columns)} ({', '.join(self.columns)})")
        for what, mapping in (("units", self.units), ("labels", self.labels)):
            unknown = sorted(set(mapping) - set(self.columns))
            if unknown:
                raise ValueError(f"table {self.name!r}: {what} name columns it does not have: {unknown}")

    def _with_unit(self, text: str, column: str) -> str:
        unit = self.units.get(column, "")
        return f"{text} ({unit})" if unit else text

    def csv_header(self) -> list[str]:
        """The CSV header: each column's name with its unit, ``"name (unit)"``."""
        return [self._with_unit(c, c) for c in self.columns]

    def headings(self) -> list[str]:
        """The HTML headings: each column's readable label with its unit."""
        return [self._with_unit(self.labels.get(c, c.replace("_", " ")), c) for c in self.columns]

    def csv(self) -> str:
        """The table as CSV text (numbers in full precision)."""
        buffer = io.StringIO()
        writer = csv.writer(buffer, lineterminator="\n")
        writer.writerow(self.csv_header())
        writer.writerows([[_csv_cell(v) for v in row] for row in self.rows])
        return buffer.getvalue()


def _csv_cell(value: Any) -> Any:
    return "" if value is None else repr(value) if isinstance(value, float) else value


def _html_cell(value: Any) -> str:
    """One ``<td>``: numbers right-aligned at 4 significant digits (the CSV keeps them all)."""
    if value is None:
        return "<td></td>"
    if hasattr(value, "__html__"):  # markup that renders itself (e.g. a Formula's MathML)
        return f"<td class='formula'>{value.__html__()}</td>"
    if isinstance(value, bool):
        return "<td>yes</td>" if value else "<td><b>no</b></td>"
    if isinstance(value, int):
        return f"<td class='num'>{value}</td>"
    if isinstance(value, float):
        text = f"{value:.4g}" if math.isfinite(value) else str(value)
        return f"<td class='num'>{html.escape(text)}</td>"
    return f"<td>{html.escape(str(value))}</td>"


#: Colours of the report's palette PNGs (:func:`figure_png`).
PALETTE_COLOURS = 256


def figure_png(figure: Any, dpi: int = 110) -> bytes:
    """The PNG bytes of a matplotlib figure as the report writes them.

    The figure is drawn at its own size (the figure modules set their margins with
    ``subplots_adjust``; ``bbox_inches="tight"`` would draw every figure twice) on a
    :class:`~trilayer.runtime.report.canvas.ReportCanvas` (each string rasterised in one pass
    and reused by the next figures: 41 % less drawing time for the report's 20 figures), its text
    rendered without font hinting (hinting is some 40 % of a text-heavy figure's drawing time
    in matplotlib 3.11, for no visible gain at 110 dpi),
    and written as a 256-colour palette PNG (:data:`PALETTE_COLOURS`, fast octree quantisation,
    zlib level 3): a line figure has few colours beyond its antialiasing shades, the palette
    image looks the same and is a third of the bytes of RGBA, and encoding it takes 40 % less
    time (measured on the report's 20 figures: 0.19 s against 0.31 s).

    Parameters
    ----------
    figure : matplotlib.figure.Figure
    dpi : int
        Resolution.

    Returns
    -------
    bytes
    """
    import matplotlib
    from PIL import Image

    from trilayer.runtime.report.canvas import ReportCanvas

    if not (isinstance(dpi, (int, float)) and not isinstance(dpi, bool) and math.isfinite(dpi) and dpi > 0):
        raise ValueError(f"dpi: expected a positive number, got {dpi!r}")
    old_dpi, old_canvas = figure.dpi, figure.canvas
    canvas = ReportCanvas(figure)
    try:
        figure.dpi = dpi
        with matplotlib.rc_context({"text.hinting": "no_hinting"}):
            canvas.draw()
        rgba = Image.frombuffer("RGBA", canvas.get_width_height(), canvas.buffer_rgba(), "raw", "RGBA", 0, 1)
        image = rgba.convert("RGB").quantize(PALETTE_COLOURS, method=Image.Quantize.FASTOCTREE)
    finally:
        figure.dpi = old_dpi
        figure.set_canvas(old_canvas)
    buffer = io.BytesIO()
    image.save(buffer, format="png", compress_level=3)
    return buffer.getvalue()


def significant(x: float, digits: int = 4) -> str:
    """``x`` with ``digits`` significant digits (``%g``), as the report prints numbers in text.

    Parameters
    ----------
    x : float
        the number.
    digits : int
        significant digits.

    Returns
    -------
    str
    """
    return f"{x:.{digits}g}"


def _columns(rows: Sequence[Mapping[str, Any]], first: Sequence[str] = ()) -> list[str]:
    """Union of the keys of ``rows``, ``first`` first, then in order of appearance."""
    keys = list(first)
    for row in rows:
        keys += [k for k in row if k not in keys]
    return keys


def _plain(value: Any) -> Any:
    """numpy scalars and bools to Python values (CSV and HTML friendly)."""
    if isinstance(value, (bool, numpy.bool_)):
        return bool(value)
    if isinstance(value, numpy.integer):
        return int(value)
    if isinstance(value, numpy.floating):
        return float(value)
    return value


@dataclass
class Report:
    """Sections of text, tables and figures, plus JSON documents, written together.

    Parameters
    ----------
    title : str
        title of ``report.html``.
    """

    title: str
    _body: list[str] = field(default_factory=list)
    _contents: list[tuple[int, str, str]] = field(default_factory=list)
    _tables: dict[str, Table] = field(default_factory=dict)
    _figures: dict[str, bytes] = field(default_factory=dict)
    _json: dict[str, Any] = field(default_factory=dict)
    _files: dict[str, str] = field(default_factory=dict)

    def heading(self, text: str, level: int = 2) -> None:
        """Start a section (listed in the table of contents when ``level`` is 2 or 3).

        Parameters
        ----------
        text : str
            the heading.
        level : int
            HTML heading level, 2 for a section, 3 for a subsection.
        """
        anchor = f"s{len(self._contents) + 1}-" + re.sub(r"[^a-z0-9]+", "-", text.lower()).strip("-")[:40]
        if level in (2, 3):
            self._contents.append((level, text, anchor))
        self._body.append(f"<h{level} id='{anchor}'>{html.escape(text)}</h{level}>")

    def text(self, paragraph: str) -> None:
        """Add a paragraph (plain text; escaped)."""
        self._body.append(f"<p>{html.escape(paragraph)}</p>")

    def table(self, name: str, caption: str, columns: Sequence[str], rows: Sequence[Sequence[Any]],
              units: Mapping[str, str] | None = None, labels: Mapping[str, str] | None = None) -> Table:
        """Add a table, shown in the HTML and written to ``tables/<name>.csv``.

        Parameters
        ----------
        name : str
            file name of ``tables/<name>.csv``.
        caption : str
            the table's caption.
        columns : sequence of str
            column names.
        rows : sequence of sequence
            the values, one sequence per row.
        units : mapping, optional
            column name -> unit (shown in the HTML heading and the CSV header).
        labels : mapping, optional
            column name -> readable HTML heading (default: the name, spaces for underscores).

        Returns
        -------
        Table
        """
        if name in self._tables:
            raise ValueError(f"table name {name!r} is used twice")
        table = Table(name, caption, tuple(columns), tuple(tuple(r) for r in rows), dict(units or {}),
                      dict(labels or {}))
        self._tables[name] = table
        head = "".join(f"<th>{html.escape(c)}</th>" for c in table.headings())
        body = "".join("<tr>" + "".join(_html_cell(v) for v in row) + "</tr>" for row in table.rows)
        # a wide table scrolls inside its own box instead of running off the page
        self._body.append(f"<div class='scroll'><table><caption>{html.escape(caption)} "
                          f"(<code>tables/{name}.csv</code>)</caption>"
                          f"<thead><tr>{head}</tr></thead><tbody>{body}</tbody></table></div>")
        return table

    def rows(self, name: str, caption: str, rows: Sequence[Mapping[str, Any]],
             columns: Sequence[str] | None = None, units: Mapping[str, str] | None = None,
             labels: Mapping[str, str] | None = None) -> Table:
        """Add a table from a list of mappings (the columns: their keys, or ``columns``).

        Parameters
        ----------
        name : str
            file name of ``tables/<name>.csv``.
        caption : str
            the table's caption.
        rows : sequence of mapping
            one mapping per row; numpy scalars become Python values.
        columns : sequence of str, optional
            the columns in order (default: every key, in order of appearance).
        units, labels : mapping, optional
            as for :meth:`table`.

        Returns
        -------
        Table
        """
        columns = _columns(rows) if columns is None else list(columns)
        return self.table(name, caption, columns, [[_plain(row.get(c)) for c in columns] for row in rows],
                          units, labels)

    def figure(self, name: str, figure: Any, caption: str, dpi: int = 110) -> None:
        """Add a matplotlib figure: embedded in the HTML and written to ``figures/<name>.png``."""
        _check_name("figure", name)
        if name in self._figures:
            raise ValueError(f"figure name {name!r} is used twice")
        png = figure_png(figure, dpi)
        self._figures[name] = png
        encoded = base64.b64encode(png).decode("ascii")
        self._body.append(f'<figure><img alt="{html.escape(caption)}" src="data:image/png;base64,{encoded}">'
                          f"<figcaption>{html.escape(caption)} (<code>figures/{name}.png</code>)</figcaption></figure>")

    def links(self, items: Sequence[tuple[str, str]]) -> None:
        """Add a list of links to files of the report folder.

        Parameters
        ----------
        items : sequence of (str, str)
            ``(relative path, text)``; each path must be a file added with :meth:`attach`.
        """
        missing = [href for href, _ in items if href not in self._files]
        if missing:
            raise ValueError(f"links: {missing} are not files of the report (attach them first)")
        self._body.append("<ul>" + "".join(f"<li><a href='{html.escape(href)}'>{html.escape(text)}</a></li>"
                                           for href, text in items) + "</ul>")

    def attach(self, path: str, text: str) -> None:
        """Add a text file written as ``<path>`` in the report folder (one sub-folder at most).

        Parameters
        ----------
        path : str
            ``"name"`` or ``"folder/name"``, plain names (e.g. ``"notebooks/fem.html"``).
        text : str
            the file's content (UTF-8).
        """
        parts = path.split("/") if isinstance(path, str) else []
        if not 1 <= len(parts) <= 2:
            raise ValueError(f"path must be 'name' or 'folder/name', got {path!r}")
        for part in parts:
            _check_name("attached file", part)
        if parts[0] in ("figures", "tables", "report.html") or path in self._files:
            raise ValueError(f"path {path!r} is taken by the report")
        if not isinstance(text, str):
            raise TypeError(f"text must be a str, got {type(text).__name__}")
        self._files[path] = text

    def json(self, name: str, document: Any) -> None:
        """Add a JSON document written as ``<name>.json`` (must be JSON-serialisable, no NaN)."""
        _check_name("json", name)
        json.dumps(document, allow_nan=False)  # fail now, not halfway through writing
        self._json[name] = document

    def update_json(self, name: str, entries: Mapping[str, Any], default: Callable[[], Mapping[str, Any]] | None = None
                    ) -> dict[str, Any]:
        """Add or replace top-level ``entries`` of the JSON document ``name`` (as :meth:`json`).

        Sections that extend a document another section wrote (``design.json``: the buildable,
        certified and distributed entries beside the control section's) use this instead of
        reading the report's documents.

        Parameters
        ----------
        name : str
            document name (``<name>.json``).
        entries : mapping
            top-level keys and their JSON-serialisable values.
        default : callable, optional
            builds the document's other entries if no section has written it yet (default:
            start from an empty document).

        Returns
        -------
        dict
            the updated document (a copy: change it through this method only).

        Raises
        ------
        TypeError
            If ``entries`` is not a mapping with string keys.
        ValueError
            If the result is not JSON-serialisable without NaN (the document is then unchanged).
        """
        if not isinstance(entries, Mapping) or not all(isinstance(k, str) for k in entries):
            raise TypeError(f"entries: expected a mapping with str keys, got {type(entries).__name__}")
        if name in self._json:
            document = dict(self._json[name])
        else:
            document = dict(default()) if default is not None else {}
        document.update(entries)
        self.json(name, document)
        return dict(document)

    def contents(self) -> str:
        """The table of contents: a nested list of links to the sections and subsections."""
        items, open_sub = [], False
        for level, text, anchor in self._contents:
            link = f"<a href='#{anchor}'>{html.escape(text)}</a>"
            if level == 3 and not open_sub:
                items.append("<ol>")
                open_sub = True
            elif level == 2 and open_sub:
                items.append("</ol>")
                open_sub = False
            items.append(f"<li>{link}</li>")
        if open_sub:
            items.append("</ol>")
        return f"<nav><h2>Contents</h2><ol>{''.join(items)}</ol></nav>" if items else ""

    def html(self) -> str:
        """The whole report as one self-contained HTML page."""
        style = ("body{font-family:system-ui,sans-serif;max-width:70em;margin:2em auto;padding:0 1em;line-height:1.45}"
                 ".scroll{overflow-x:auto;margin:1em 0}table{border-collapse:collapse;font-size:90%}"
                 "td,th{border:1px solid #bbb;padding:.2em .5em;text-align:left;vertical-align:top}"
                 "td.num{text-align:right;font-variant-numeric:tabular-nums;white-space:nowrap}"
                 "th{background:#eee}caption{caption-side:top;text-align:left;font-weight:600;padding:.3em 0}"
                 "img{max-width:100%}figure{margin:1.5em 0}figcaption{font-size:90%;color:#333}"
                 "nav ol{margin:.2em 0}nav{border:1px solid #ddd;padding:.5em 1em;background:#fafafa}"
                 "td.formula math{font-size:110%}td.formula{min-width:12em}")
        return (f"<!DOCTYPE html>\n<html lang='en'><head><meta charset='utf-8'><title>{html.escape(self.title)}</title>"
                f"<style>{style}</style></head><body><h1>{html.escape(self.title)}</h1>\n"
                + self.contents() + "\n" + "\n".join(self._body) + "\n</body></html>\n")

    def write(self, out: str | os.PathLike) -> pathlib.Path:
        """Write the report folder ``out`` whole, replacing an earlier one only when complete."""

        def fill(folder: pathlib.Path) -> None:
            (folder / "figures").mkdir()
            (folder / "tables").mkdir()
            for name, png in self._figures.items():
                (folder / "figures" / f"{name}.png").write_bytes(png)
            for name, table in self._tables.items():
                (folder / "tables" / f"{name}.csv").write_text(table.csv(), encoding="utf-8")
            for name, document in self._json.items():
                (folder / f"{name}.json").write_text(json.dumps(document, indent=2, allow_nan=False) + "\n",
                                                     encoding="utf-8")
            for path, text in self._files.items():
                target = folder / path
                target.parent.mkdir(exist_ok=True)
                target.write_text(text, encoding="utf-8")
            (folder / "report.html").write_text(self.html(), encoding="utf-8")

        write_folder(out, fill)
        return pathlib.Path(out)

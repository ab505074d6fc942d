"""Progress of long computations: a heartbeat line naming the stage and how far it is.

A stage that runs for more than a few seconds must not be silent. Wrap it in
:func:`heartbeat`; a background thread prints ``"<stage>: 40 % (<note>)"`` every ``interval``
seconds (default 5) until the stage ends, and code deep inside the stage reports how far it got
with :func:`report` without any argument plumbing (a no-op when no heartbeat is active, so
library code may call it freely)::

    from trilayer.runtime import progress

    with progress.heartbeat("verification"):
        for k, chunk in enumerate(chunks):
            work(chunk)
            progress.report((k + 1) / len(chunks), f"chunk {k + 1}")

Nested heartbeats report into the innermost one; its line names the outer stages too
(``"control / loop shaping: 40 %"``). Lines go to stdout, flushed, or to the ``out`` callable.
The heartbeat measures nothing and changes no result.
"""

from __future__ import annotations

import contextlib
import sys
import threading
import time
from collections.abc import Callable, Iterator

__all__ = ["Heartbeat", "heartbeat", "report", "DEFAULT_INTERVAL"]

#: Seconds between two heartbeat lines.
DEFAULT_INTERVAL = 5.0

_STACK: list["Heartbeat"] = []
_LOCK = threading.Lock()


def _print(line: str) -> None:
    print(line, file=sys.stdout, flush=True)


class Heartbeat:
    """A stage with a progress fraction and a note, printed every ``interval`` seconds.

    Parameters
    ----------
    stage : str
        Name of the stage (first word of every line).
    interval : float
        Seconds between lines, > 0.
    out : callable, optional
        Receives each line; default prints to stdout, flushed.

    Attributes
    ----------
    fraction : float or None
        Last reported progress in [0, 1] (None: unknown).
    note : str
        Last reported note.
    """

    def __init__(self, stage: str, interval: float = DEFAULT_INTERVAL,
                 out: Callable[[str], None] | None = None) -> None:
        if not isinstance(stage, str) or not stage:
            raise ValueError(f"stage must be a non-empty string, got {stage!r}")
        if isinstance(interval, bool) or not isinstance(interval, (int, float)) or not interval > 0:
            raise ValueError(f"interval must be a number of seconds > 0, got {interval!r}")
        self.stage, self.interval = stage, float(interval)
        self.out = _print if out is None else out
        self.fraction: float | None = None
        self.note = ""
        self.t0 = time.perf_counter()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def update(self, fraction: float | None = None, note: str = "") -> None:
        """Record progress (``fraction`` in [0, 1], clipped) and a short note."""
        if fraction is not None:
            self.fraction = min(max(float(fraction), 0.0), 1.0)
        self.note = str(note)

    def line(self) -> str:
        """The current heartbeat line."""
        with _LOCK:
            names = [h.stage for h in _STACK[:_STACK.index(self) + 1]] if self in _STACK else [self.stage]
        text = " / ".join(names) + ":"
        if self.fraction is not None:
            text += f" {100.0 * self.fraction:.0f} %"
        if self.note:
            text += f" ({self.note})"
        return text + f" [{time.perf_counter() - self.t0:.0f} s]"

    def _beat(self) -> None:
        while not self._stop.wait(self.interval):
            self.out("    " + self.line())

    def start(self) -> "Heartbeat":
        """Start the background thread (also done by ``with``)."""
        with _LOCK:
            _STACK.append(self)
        self._thread = threading.Thread(target=self._beat, name=f"heartbeat: {self.stage}", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stop the thread; no line is printed after this returns."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join()
        with _LOCK:
            if self in _STACK:
                _STACK.remove(self)

    def __enter__(self) -> "Heartbeat":
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()


@contextlib.contextmanager
def heartbeat(stage: str, interval: float = DEFAULT_INTERVAL,
              out: Callable[[str], None] | None = None) -> Iterator[Heartbeat]:
    """Run the ``with`` block as a stage with a heartbeat line every ``interval`` seconds.

    Parameters
    ----------
    stage : str
        Name of the stage.
    interval : float
        Seconds between lines.
    out : callable, optional
        Receives each line (default: stdout, flushed).

    Yields
    ------
    Heartbeat
    """
    beat = Heartbeat(stage, interval, out)
    with beat:
        yield beat


def report(fraction: float | None = None, note: str = "") -> None:
    """Tell the innermost active heartbeat how far its stage is (no-op when none is active).

    Parameters
    ----------
    fraction : float, optional
        Progress of the innermost stage in [0, 1].
    note : str
        What is being done now (e.g. ``"round 2"``).
    """
    with _LOCK:
        beat = _STACK[-1] if _STACK else None
    if beat is not None:
        beat.update(fraction, note)

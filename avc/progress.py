"""Progress of long calls on stderr: one rule for the scripting API and the library.

Every long function of :mod:`avc.api` (and :func:`avc.identify.select_order`, the exact frequency
sweep) takes ``progress``:

* ``None`` (the default): a tqdm bar when stderr is a terminal, nothing otherwise - the rule of
  tqdm itself (``disable=None``), so a script run in a terminal shows what it is doing while a log
  file, a pipe, a notebook's captured stderr or CI stays clean;
* ``True``: always (e.g. to see the bars in a log file);
* ``False``: never.

The environment variable ``AVC_QUIET`` (any value but empty or ``0``) silences every bar and every
progress message of avc, even ``progress=True`` (the sweeps of :func:`avc.parallel.sweep`, the step
lines of ``avc run``, the messages of ``avc diagnose``), and so does a :func:`silenced` block.

A call of several stages (``avc.api.frf``: the plant, then the response) shows one bar over its
stages, the running stage named beside it; a loop (the frequencies of an exact sweep, the orders of
``select_order``) shows a bar over its items, below the stage bar. Work deep inside the library (the
elements of the FEM assembly, the solves of the modal analysis) is counted by a :class:`Counter`,
shown below the bar of the call that shows progress (a :class:`Stages` or :func:`showing` block) and
silent otherwise; it redraws at most every :data:`INTERVAL` seconds, so counting costs one addition.
"""

from __future__ import annotations

import os
import sys
import time
from contextlib import contextmanager

#: Environment variable that silences every progress bar.
QUIET_ENV = "AVC_QUIET"

#: Seconds between two redraws of a :class:`Counter`.
INTERVAL = 0.25

_silenced = [0]                      # depth of the active silenced() blocks
_shown = []                          # whether each enclosing showing() block shows progress, innermost last


def quiet() -> bool:
    """``AVC_QUIET`` is set (to anything but empty or ``0``), or a :func:`silenced` block is active."""
    return _silenced[0] > 0 or os.environ.get(QUIET_ENV, "").strip() not in ("", "0")


@contextmanager
def silenced(on: bool = True):
    """No progress bar inside the block (when ``on``)."""
    _silenced[0] += bool(on)
    try:
        yield
    finally:
        _silenced[0] -= bool(on)


def resolve(progress=None) -> bool:
    """Whether to show progress: ``AVC_QUIET`` wins, then ``progress``, then (``None``) whether
    stderr is a terminal."""
    if quiet():
        return False
    if progress is None:
        isatty = getattr(sys.stderr, "isatty", None)
        return bool(isatty and isatty())
    return bool(progress)


@contextmanager
def showing(progress=None):
    """Inside the block, the :class:`Counter` of the library's inner loops show by ``progress`` (the
    rule of :func:`resolve`); every :class:`Stages` is such a block."""
    _shown.append(resolve(progress))
    try:
        yield
    finally:
        _shown.pop()


def messages(say=None):
    """``say`` (a callable taking one progress message, or ``None``: none), silent while
    :func:`quiet`."""
    def forward(message):
        if say is not None and not quiet():
            say(message)
    return forward


def bar(iterable=None, *, desc: str, total=None, unit: str = "it", progress=None, leave: bool = True):
    """A tqdm bar on stderr, disabled unless :func:`resolve` says otherwise (iterating a disabled
    bar yields the items unchanged)."""
    from tqdm import tqdm
    return tqdm(iterable, desc=desc, total=total, unit=unit, file=sys.stderr, leave=leave,
                disable=not resolve(progress), dynamic_ncols=True)


class Stages:
    """A bar over the stages of one call: ``step(text)`` closes the running stage and names the next
    one; leaving the ``with`` block normally closes the last.

    >>> with Stages("avc.frf", 2, progress=False) as stages:
    ...     stages.step("plant")
    ...     stages.step("response")
    """

    def __init__(self, desc: str, total: int, progress=None):
        self.bar = bar(desc=desc, total=total, unit="stage", progress=progress)
        self.running = False
        self._showing = showing(progress)

    def step(self, text: str):
        if self.running:
            self.bar.update(1)
        self.running = True
        self.bar.set_postfix_str(text, refresh=True)

    def __enter__(self):
        self._showing.__enter__()
        return self

    def __exit__(self, exc_type, exc, tb):
        self._showing.__exit__(exc_type, exc, tb)
        if exc_type is None and self.running:
            self.bar.set_postfix_str("done", refresh=False)
            self.bar.update(1)
        self.bar.close()
        return False


class Counter:
    """A count of work items (elements assembled, linear solves) of an inner loop, shown as a bar
    below the enclosing call's when that call shows progress (:func:`showing`), silent otherwise.

    ``add(n)`` costs one addition while silent and a clock reading when shown; the bar is redrawn at
    most every :data:`INTERVAL` seconds. ``note(text)`` names the running phase beside it.

    >>> with Counter("FEM assembly", total=12, unit="element") as count:
    ...     for _ in range(12):
    ...         count.add()
    """

    def __init__(self, desc: str, total=None, unit: str = "it"):
        self.n = 0
        shown = bool(_shown) and _shown[-1] and not quiet()
        self._bar = bar(desc=desc, total=total, unit=unit, progress=True, leave=False) if shown else None
        self._due = 0.0

    def add(self, n: int = 1):
        self.n += n
        if self._bar is not None and time.monotonic() >= self._due:
            self._draw()

    def note(self, text: str):
        if self._bar is not None:
            self._bar.set_postfix_str(text, refresh=False)
            self._draw()

    def _draw(self):
        self._bar.n = self.n
        self._bar.refresh()
        self._due = time.monotonic() + INTERVAL

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        if self._bar is not None:
            self._draw()                 # the final count, then the bar is cleared (leave=False)
            self._bar.close()
        return False

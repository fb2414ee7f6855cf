"""Progress of long calls on stderr: one rule for the scripting API and the library.

Every long function of :mod:`avc.api` (and :func:`avc.identify.select_order`, the exact frequency
sweep) takes ``progress``:

* ``None`` (the default): a tqdm bar when stderr is a terminal, nothing otherwise - the rule of
  tqdm itself (``disable=None``), so a script run in a terminal shows what it is doing while a log
  file, a pipe, a notebook's captured stderr or CI stays clean;
* ``True``: always (e.g. to see the bars in a log file);
* ``False``: never.

The environment variable ``AVC_QUIET`` (any value but empty or ``0``) silences every bar, even
``progress=True``, and so does a :func:`silenced` block (``avc run --quiet``).

A call of several stages (``avc.api.frf``: the plant, then the response) shows one bar over its
stages, the running stage named beside it; a loop (the frequencies of an exact sweep, the orders of
``select_order``) shows a bar over its items, below the stage bar.
"""

from __future__ import annotations

import os
import sys
from contextlib import contextmanager

#: Environment variable that silences every progress bar.
QUIET_ENV = "AVC_QUIET"

_silenced = [0]                      # depth of the active silenced() blocks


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

    def step(self, text: str):
        if self.running:
            self.bar.update(1)
        self.running = True
        self.bar.set_postfix_str(text, refresh=True)

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        if exc_type is None and self.running:
            self.bar.set_postfix_str("done", refresh=False)
            self.bar.update(1)
        self.bar.close()
        return False

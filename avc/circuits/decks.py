"""Security checks for deck text that avc did not write itself.

ngspice runs the commands of a ``.control`` ... ``.endc`` block (among them
``shell``), treats a file whose first line is ``*ng_script`` as a script, and
expands backticks in its command language.  A deck given to ``avc spice``
and any file it (or a vendor op-amp model) ``.include``\\ s is therefore
refused if it contains any of these, before anything is written or run.
"""

from __future__ import annotations

import re
from pathlib import Path

from avc.circuits.netlist import check_text
from avc.errors import InvalidRequestError

_BANNED = re.compile(r"\.control|\.endc|ng_script|`", re.IGNORECASE)
_INCLUDE = re.compile(r"^\s*\.(?:include|inc|lib)\s+(.*)$", re.IGNORECASE)
_MAX_DEPTH = 8


def _include_target(line):
    inc = _INCLUDE.match(line)
    if not inc or not inc.group(1).strip():
        return None
    return inc.group(1).strip().split()[0].strip('"\'')


def _resolve(target, base):
    path = Path(target)
    return path if base is None or path.is_absolute() else Path(base) / path


def check_deck_text(text, source="deck", _depth=0, _base=None):
    """Refuse ``text`` if it holds a control block, a script marker or a backtick.

    Included files (``.include``, ``.inc``, ``.lib``) are checked the same way,
    relative to ``_base`` (the deck's folder).

    Raises
    ------
    InvalidRequestError
        Naming the file and line of the first offending construct.
    """
    if _depth > _MAX_DEPTH:
        raise InvalidRequestError("includes nested too deeply", file=source)
    for number, line in enumerate(text.splitlines(), start=1):
        found = _BANNED.search(line)
        if found:
            raise InvalidRequestError(f"refused: {found.group(0)!r} is not allowed in a deck",
                                      file=source, line=number)
        target = _include_target(line)
        if target is not None:
            check_include_file(str(_resolve(target, _base)), _depth + 1)
    return text


def prepare_user_deck(text, source, analyses=()):
    """Check a user deck, make its includes absolute and add ``analyses`` before ``.end``.

    Returns the text to run from a temporary folder.
    """
    base = Path(source).resolve().parent
    check_deck_text(text, source=str(source), _base=base)
    lines, ended = [], False
    for line in text.splitlines():
        target = _include_target(line)
        if target is not None:
            keyword, _, *rest = line.split()
            line = " ".join([keyword, f'"{_resolve(target, base).resolve()}"'] + rest)
        if line.strip().lower() == ".end":
            lines += [a.spice() for a in analyses]
            ended = True
        lines.append(line)
    if not ended:
        lines += [a.spice() for a in analyses] + [".end"]
    if not any(l.strip().lower().startswith((".tran", ".ac", ".op", ".dc")) for l in lines):
        raise InvalidRequestError("the deck has no analysis; give --tran or --ac", file=source)
    return "\n".join(lines) + "\n"


def check_include_file(path, _depth=0):
    """Check a file to be ``.include``\\ d: safe name, exists, safe content."""
    check_text(path, "include path")
    p = Path(path)
    if not p.is_file():
        raise InvalidRequestError("included model file not found", file=path)
    try:
        text = p.read_text(encoding="utf-8", errors="replace")
    except OSError as exc:
        raise InvalidRequestError(f"cannot read included file ({exc})", file=path) from None
    check_deck_text(text, source=path, _depth=_depth, _base=p.parent)
    return path

"""What a deck may contain before ngspice runs it: an allow-list of cards, includes expanded.

ngspice runs the commands of a ``.control`` ... ``.endc`` block (among them ``shell``), treats a
deck whose title is ``*ng_script`` as a script, and takes any card whose first word *starts* with
``.inc`` or ``.lib`` as an include (``.incX path`` includes ``path``), resolving a relative path
from its working folder before the deck's.  So a deck is not searched for bad words: every card
must be one avc needs (:data:`DOT_CARDS`, :data:`ELEMENT_LETTERS`), matched on its whole first
word, and every ``.include``/``.lib`` file is read, checked the same way and written *inline* into
the one deck ngspice receives (:func:`checked_deck`), so ngspice never opens a file but that deck.

Each line is checked byte by byte as ngspice reads it: lines end at ``\\n`` only; a control
character other than a tab (a lone carriage return, a form feed, NUL) is refused, and so are
non-ASCII bytes outside comments, a comment line beginning ``*#``, and the strings ``.control``,
``.endc``, ``ng_script`` and the backtick anywhere.  An include path with a quote, a space, a
``$``, a ``~`` or a backslash is refused (ngspice and the checker could resolve it differently).
The number of points the analyses ask for (``.tran``, ``.ac``, ``.dc``) is estimated and refused
above the ``spice_points`` limit (:mod:`avc.io.limits`).  ``docs/limits.md`` lists the cards.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

from avc.errors import InvalidRequestError, excerpt
from avc.io import limits

#: dot-cards a deck may hold (whole first word, any case)
DOT_CARDS = (".subckt", ".ends", ".model", ".param", ".func", ".global", ".ic", ".nodeset",
             ".temp", ".tran", ".ac", ".op", ".dc", ".include", ".inc", ".lib", ".endl", ".end")
#: first letters of the element cards a deck may hold (no A: XSPICE code models read files;
#: no N: OSDI devices load compiled code)
ELEMENT_LETTERS = frozenset("BCDEFGHIJKLMQRSTVWX")
#: strings refused anywhere, comments included
BANNED = (".control", ".endc", "ng_script", "`")
#: the title line of every deck given to ngspice
TITLE = "* deck checked by avc (includes inline)"
MAX_DEPTH = 8

_PATH_BAD = re.compile(r"""[\s'"`$\\;]|^~""")
_ELEMENT_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_$#.\[\]!<>-]*\Z")
_SCALE = {"t": 1e12, "g": 1e9, "meg": 1e6, "k": 1e3, "mil": 25.4e-6, "m": 1e-3, "u": 1e-6,
          "n": 1e-9, "p": 1e-12, "f": 1e-15, "a": 1e-18}
_NUMBER = re.compile(r"([+-]?(?:\d+\.?\d*|\.\d+)(?:e[+-]?\d+)?)(meg|mil|[tgkmunpfa])?[a-z]*",
                     re.IGNORECASE)


def _refuse(message, source, line):
    raise InvalidRequestError(f"refused: {message}", file=source, line=line)


def _as_bytes_text(text) -> str:
    """The deck as ngspice sees it: one character per byte (Latin-1 view of the bytes)."""
    data = text if isinstance(text, bytes) else text.encode("utf-8")
    return data.decode("latin-1")


class _Flattener:
    """Reads a deck and its includes into one list of checked lines."""

    def __init__(self):
        self.out: list[str] = []
        self.stack: list[Path] = []
        self.bytes = 0

    def deck(self, text, source, base, title=True):
        self._lines(_as_bytes_text(text), source, base, title=title, section=None)

    def include(self, path: Path, section, source, line):
        from avc.io.files import read_bytes
        if len(self.stack) >= MAX_DEPTH:
            _refuse(f"includes nested more than {MAX_DEPTH} deep", source, line)
        real = path.resolve()
        if real in self.stack:
            _refuse(f"{path} includes itself", source, line)
        data = read_bytes(path, "included file", InvalidRequestError, limit="text_bytes")
        self.stack.append(real)
        self.out.append(f"* included: {_comment_safe(str(path))}" + (f" section {section}" if section else ""))
        self._lines(data.decode("latin-1"), str(path), path.parent, title=False, section=section)
        self.stack.pop()

    def _lines(self, text, source, base, title, section):
        quote = title            # quote a refused card of the user's deck, not of a file it includes
        lines = text.split("\n")
        if section is not None and not any(_is_section_start(l, section) for l in lines):
            raise InvalidRequestError(f"no '.lib {section}' section in this library", file=source)
        inside, taking, last = None, section is None, None     # inside: a .lib definition's name
        for number, raw in enumerate(lines, start=1):
            line = raw[:-1] if raw.endswith("\r") else raw
            _check_characters(line, source, number)
            self.bytes += len(line) + 1
            limits.check("text_bytes", self.bytes, "the deck with its includes", file=source)
            if title and number == 1:
                self.out.append(TITLE)
                self.out.append("* title: " + line.lstrip("* \t") if line.strip() else "*")
                continue
            stripped = line.lstrip(" \t")
            if not stripped or stripped[0] == "*":
                if stripped.startswith("*#"):
                    _refuse("a comment beginning '*#' is a command to ngspice", source, number)
                if taking:
                    self.out.append(line)
                continue
            if any(ord(c) > 126 for c in stripped):
                _refuse("a non-ASCII character outside a comment", source, number)
            if stripped[0] == "+":
                if last is None:
                    _refuse("a continuation line ('+') without a card before it", source, number)
                if taking:
                    self.out.append(line)
                continue
            word = stripped.split()[0].lower()
            shown = f"the card {excerpt(word, 16)}" if quote else "this line"
            if word[0] == ".":
                if word not in DOT_CARDS:
                    _refuse(f"{shown} is not a card avc runs (dot-cards: {' '.join(DOT_CARDS)})",
                            source, number)
                args = stripped.split()[1:]
                if word == ".lib" and len(args) == 1:          # a section definition starts
                    if inside is not None:
                        _refuse("a .lib section inside another", source, number)
                    inside = args[0].lower()
                    taking = section is not None and inside == section.lower()
                    last = None
                    continue
                if word == ".endl":
                    if inside is None:
                        _refuse(".endl without .lib", source, number)
                    inside, taking, last = None, section is None, None
                    continue
                if word == ".end":
                    if not title:                                 # an include's .end ends the file
                        return
                    break
                last = word
                if word in (".include", ".inc", ".lib"):
                    path, sub = _include_args(word, args, source, number)
                    if taking:
                        self.include(_resolve(path, base, source, number), sub, source, number)
                    last = None
                    continue
            else:
                if stripped[0].upper() not in ELEMENT_LETTERS or not _ELEMENT_NAME.match(word):
                    _refuse(f"{shown} is not a card avc runs (an element's name begins with one of "
                            f"{''.join(sorted(ELEMENT_LETTERS))}; docs/limits.md lists the cards)",
                            source, number)
                last = word
            if taking:
                self.out.append(line)
        if inside is not None:
            _refuse(f"'.lib {inside}' without '.endl'", source, len(lines))


def _is_section_start(line, section) -> bool:
    parts = line.strip().split()
    return len(parts) == 2 and parts[0].lower() == ".lib" and parts[1].lower() == section.lower()


def _comment_safe(text) -> str:
    return "".join(c if 32 <= ord(c) < 127 else "?" for c in text)


def _check_characters(line, source, number):
    for c in line:
        if (ord(c) < 32 and c != "\t") or ord(c) == 127:
            _refuse(f"control character {ord(c):#04x} in the line", source, number)
    low = line.lower()
    for word in BANNED:
        if word in low:
            _refuse(f"{word!r} is not allowed in a deck (it would run commands)", source, number)


def _include_args(word, args, source, number):
    want = 2 if word == ".lib" else 1
    if len(args) != want:
        usage = ".lib PATH SECTION" if word == ".lib" else f"{word} PATH"
        _refuse(f"expected '{usage}'", source, number)
    path = args[0]
    if len(path) >= 2 and path[0] == path[-1] == '"':
        path = path[1:-1]
    if not path or _PATH_BAD.search(path):
        _refuse(f"include path {excerpt(args[0], 60)}: no spaces, quotes, '$', '~', ';' or "
                "backslashes (ngspice could resolve it otherwise)", source, number)
    return path, (args[1] if word == ".lib" else None)


def _resolve(path, base, source, number) -> Path:
    p = Path(path)
    if p.is_absolute():
        return p
    if base is None:
        _refuse(f"relative include path {excerpt(path, 60)} in a deck without a folder", source, number)
    return Path(base) / p


def checked_deck(text, source="deck", base=None, analyses=()) -> str:
    """The deck ngspice may run: every card allowed, every include inline, one ``.end``.

    Parameters
    ----------
    text : str or bytes
        The deck; its first line is its title (kept as a comment).
    source : str
        Its name in error messages (a file name).
    base : path, optional
        The folder relative include paths are taken from (the deck's); without it they are refused.
    analyses : sequence
        Objects with a ``spice()`` method, added before ``.end``.

    Returns
    -------
    str
        The flattened deck (Latin-1 view of its bytes: write it back with that encoding).

    Raises
    ------
    InvalidRequestError
        Naming the file and line of the first card that is not allowed, or a bad include.
    ResourceLimitError
        The analyses ask for more points than the ``spice_points`` limit.
    """
    flat = _Flattener()
    flat.deck(text, str(source), base)
    lines = flat.out + [a.spice() for a in analyses] + [".end"]
    check_points(lines, source)
    return "\n".join(lines) + "\n"


def prepare_user_deck(text, source, analyses=()):
    """A user deck (``avc spice DECK``) checked, its includes inline (relative to the deck's folder)
    and ``analyses`` added; refused if it has no analysis."""
    deck = checked_deck(text, str(source), Path(source).resolve().parent, analyses)
    cards = [l.strip().lower() for l in deck.splitlines()]
    if not any(c.split()[0] in (".tran", ".ac", ".op", ".dc") for c in cards if c):
        raise InvalidRequestError("the deck has no analysis; give --tran or --ac", file=source)
    return deck


def check_include_file(path) -> str:
    """Check a file to be ``.include``\\ d (a vendor model): a regular file of allowed cards whose
    own includes are allowed too.  Returns its absolute path."""
    return _read_include(path)[0]


def subcircuits(path) -> tuple[str, dict]:
    """The absolute path of a model file, checked as :func:`check_include_file` does, and
    ``{NAME: number of pins}`` of its ``.subckt`` cards (its includes' too)."""
    path, lines = _read_include(path)
    out = {}
    for line in _cards(lines):
        parts = line.split()
        if parts and parts[0].lower() == ".subckt" and len(parts) >= 2:
            pins = 0
            for p in parts[2:]:
                if "=" in p or p.lower().startswith("params:"):
                    break
                pins += 1
            out[parts[1].upper()] = pins
    return path, out


def _read_include(path):
    p = Path(path)
    if not p.is_absolute():
        p = p.resolve()
    if _PATH_BAD.search(str(p)):
        raise InvalidRequestError("include path with a space, quote, '$', '~', ';' or backslash",
                                  file=excerpt(path, 80))
    flat = _Flattener()
    flat.include(p, None, str(p), None)
    return str(p), flat.out


def _cards(lines):
    """Cards with their continuation lines joined (comments dropped)."""
    cards = []
    for line in lines:
        s = line.strip()
        if not s or s.startswith("*"):
            continue
        if s.startswith("+") and cards:
            cards[-1] += " " + s[1:]
        else:
            cards.append(s)
    return cards


def spice_number(text) -> float:
    """A SPICE number with its scale suffix (``10u``, ``1meg``, ``2.5e-3s``); ``ValueError`` otherwise."""
    m = _NUMBER.fullmatch(text.strip())
    if not m:
        raise ValueError(text)
    return float(m.group(1)) * _SCALE.get((m.group(2) or "").lower(), 1.0)


def analysis_points(card) -> float:
    """Points an analysis card produces (transient: span over the smallest step; AC: per decade,
    octave or linear; DC: the sweep's values); ``ValueError`` if it cannot be read."""
    parts = card.replace("(", " ").replace(")", " ").split()
    word = parts[0].lower()
    if word == ".op":
        return 1.0
    args = [p for p in parts[1:] if p.lower() not in ("uic",)]
    if word == ".tran":
        step, stop = spice_number(args[0]), spice_number(args[1])
        start = spice_number(args[2]) if len(args) > 2 else 0.0
        tmax = spice_number(args[3]) if len(args) > 3 else step
        span = stop - start
        if not (step > 0 and tmax > 0 and span > 0):
            raise ValueError(card)
        return span / min(step, tmax, span / 50)
    if word == ".ac":
        kind, n, f1, f2 = args[0].lower(), spice_number(args[1]), spice_number(args[2]), spice_number(args[3])
        if not (n >= 1 and 0 < f1 <= f2):
            raise ValueError(card)
        spans = {"dec": math.log10(f2 / f1), "oct": math.log2(f2 / f1), "lin": None}
        if kind not in spans:
            raise ValueError(card)
        return n if kind == "lin" else n * spans[kind] + 1
    if word == ".dc":
        total = 1.0
        for i in range(0, len(args) - 3, 4):
            start, stop, incr = (spice_number(a) for a in args[i + 1:i + 4])
            if incr == 0:
                raise ValueError(card)
            total *= abs(stop - start) / abs(incr) + 1
        return total
    return 0.0


def check_points(lines, source="deck") -> float:
    """Refuse a deck whose analyses ask for more points than the ``spice_points`` limit."""
    total = 0.0
    for card in _cards(lines):
        word = card.split()[0].lower()
        if word in (".tran", ".ac", ".dc", ".op"):
            try:
                total += analysis_points(card)
            except (ValueError, IndexError, ZeroDivisionError, OverflowError):
                raise InvalidRequestError(f"cannot read the analysis {excerpt(card, 60)}: give numbers "
                                          "(with SPICE suffixes) for its values", file=source) from None
    limits.check("spice_points", total, "the analyses of the deck", file=source)
    return total

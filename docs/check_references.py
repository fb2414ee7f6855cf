"""List the citations in the repository and report those without an entry in references.md.

A citation is a table, figure, equation or section number written after its keyword:
``Table 11``, ``Tables 9-11``, ``Tables 15/16``, ``Figure 73``, ``Figures 65-67``, ``eq. 2.76``,
``eqs. 2.74 and 2.75``, ``eqs. 2.85-2.89``, ``Section 3.6.2.2``, ``Sections 2.6.2, 3.2.2``,
``Chapter 3``, ``Sec. 11.4``.  Ranges are expanded (``eqs. 3.15-3.17`` cites 3.15, 3.16 and 3.17;
a section range expands its last component), and a list after a plural keyword may carry a
parenthesis after each item (``eqs. 2.58-2.59 (condensation), 2.60 (damping)``).

Each citation is attributed to the work named last before it in the same paragraph (within
``WINDOW`` characters): the thesis (the word "thesis") or one of ``WORKS``; with no name before it,
to the thesis.  A thesis citation is resolved when ``docs/references.md`` has its anchor
(``table-11``, ``figure-73``, ``eq-2-76``, ``section-3-6-2-2``; chapters are sections); a citation
of another work is resolved when that work's bibliography entry (the text after its anchor, up to
the next anchor) cites the same number.  The anchor scheme is stated at the top of references.md.

Usage::

    python docs/check_references.py            # report unresolved citations; exit 1 if any
    python docs/check_references.py --list     # every citation: file:line, work, anchor
    python docs/check_references.py --summary  # cited numbers per kind

References
----------
Thesis, "Numerical and experimental active control for a vibration system using advanced beam
elements" (see docs/references.md).
"""

from __future__ import annotations

import argparse
import re
import sys
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
REFERENCES = ROOT / "docs" / "references.md"
SCANNED = ("avc", "docs", "tests", "models", "benchmarks", "README.md")
SUFFIXES = {".py", ".md", ".toml", ".cir", ".csv", ".json", ".txt", ".cfg", ".ini", ".yaml", ".yml"}
# the page itself and the files that quote the citation syntax as examples
EXCLUDED = {"docs/references.md", "docs/check_references.py", "tests/test_references.py"}
SKIPPED_DIRS = {".venv", ".git", "__pycache__", ".pytest_cache", "node_modules"}
WINDOW = 200

#: Other literature cited by number: bibliography anchor in references.md -> name pattern.
WORKS = {
    "ref-skogestad-postlethwaite-2005": r"Skogestad",
    "ref-craig-kurdila-2006": r"Craig and Kurdila",
    "ref-chopra-2012": r"Chopra",
    "ref-ljung-1999": r"Ljung",
    "ref-wilkinson-1965": r"Wilkinson",
    "ref-astrom-wittenmark-1997": r"Wittenmark",
    "ref-hughes-2000": r"Hughes, The Finite Element Method|Hughes \(2000\)",
    "ref-franklin-powell-workman-1998": r"Franklin",
    "ref-ogata": r"Ogata",
    "ref-blevins-1979": r"Blevins",
    "ref-carrera-2014": r"Carrera et al\.?,? \(?2014",
    "ref-dai-1989": r"\bDai\b",
    "ref-antoulas-2005": r"Antoulas",
    "ref-moheimani-fleming-2006": r"Moheimani",
    "ref-roache-1998": r"Roache",
    "ref-preumont-2011": r"Preumont",
    "ref-zhou-doyle-glover-1996": r"Zhou, Doyle",
}
THESIS = r"\bthesis"

KEYWORDS = {
    "table": ("tables", "table"),
    "figure": ("figures", "figure", "figs.", "fig."),
    "eq": ("equations", "equation", "eqs.", "eq."),
    "section": ("sections", "section", "secs.", "sec.", "chapters", "chapter", "ch.", "§"),
}
_KW = {word: (kind, word.endswith("s") or word.endswith("s.")) for kind, words in KEYWORDS.items()
       for word in words}
_KW["§"] = ("section", True)
# a keyword, then a number after a blank (``Table 5``; ``eq.2.1`` and ``§2.8`` need none:
# ``TABLE5`` and ``table10`` are identifiers)
_KW_RE = re.compile(
    r"(?<![\w.])(" + "|".join(re.escape(w) for w in sorted(_KW, key=len, reverse=True)) + r")"
    r"(?:(?<=[.§])[ \t\u00a0]*|[ \t\u00a0]+)(?=\d)", re.IGNORECASE)
# a number: tables and figures are integers, equations C.N (or C.N.M in other books),
# sections any depth; "8-1" and "5-21" are other books' compound numbers
_NUM = re.compile(r"\d+(?:\.\d+)*")
_RANGE = re.compile(r"[ \t]*(?:-|–|—|to)[ \t]*")
_SEP = re.compile(r"[ \t]*(?:,|/|&|\band\b)[ \t\n#*]*")
_PAREN = re.compile(r"[ \t]*\([^()\n]{0,160}\)")
_ANCHOR = re.compile(r'<a id="([^"]+)"></a>')


@dataclass(frozen=True)
class Citation:
    path: str
    line: int
    kind: str          # table | figure | eq | section
    number: str        # "11", "2.76", "3.6.2.2", "8-1"
    work: str          # "thesis" or a key of WORKS

    @property
    def anchor(self) -> str:
        return anchor(self.kind, self.number)


def anchor(kind: str, number: str) -> str:
    """Anchor of a thesis entry: ``table-11``, ``figure-73``, ``eq-2-76``, ``section-3-6-2-2``."""
    return f"{kind}-" + re.sub(r"[^0-9]+", "-", number)


def _valid(kind: str, number: str) -> bool:
    if kind in ("table", "figure"):
        return number.isdigit()
    if kind == "eq":
        return re.fullmatch(r"\d+\.\d+(\.\d+)?", number) is not None
    return True


def _compound(kind: str, first: str, second: str) -> bool:
    """``Table 8-1``, ``eq. 5-21``: another book's chapter-number form, not a range."""
    if not (first.isdigit() and second.isdigit()):
        return False
    return kind == "eq" or int(second) <= int(first)


def _expand(first: str, last: str) -> list[str]:
    """Numbers of the range ``first``-``last`` (same prefix, increasing last component)."""
    a, b = first.split("."), last.split(".")
    if len(a) != len(b) or a[:-1] != b[:-1]:
        return [first, last]
    lo, hi = int(a[-1]), int(b[-1])
    if not lo < hi <= lo + 80:
        return [first, last]
    return [".".join(a[:-1] + [str(k)]) for k in range(lo, hi + 1)]


def _numbers(text: str, pos: int, plural: bool, kind: str) -> list[str]:
    """Parse the number list at ``text[pos:]``."""
    return _number_list(text, pos, plural, kind)[0]


def _number_list(text: str, pos: int, plural: bool, kind: str) -> tuple[list[str], int]:
    """The number list at ``text[pos:]`` and the position after its last number."""
    out: list[str] = []
    end = pos
    while True:
        m = _NUM.match(text, pos)
        if not m:
            break
        first, pos = m.group(), m.end()
        last = first
        r = _RANGE.match(text, pos)
        m2 = _NUM.match(text, r.end()) if r else None
        if m2 and _compound(kind, first, m2.group()) and "-" in r.group():
            first = last = f"{first}-{m2.group()}"
            pos = m2.end()
        elif not _valid(kind, first):
            break
        elif m2 and _valid(kind, m2.group()):
            last, pos = m2.group(), m2.end()
        out.extend(_expand(first, last) if last != first else [first])
        end = pos
        if plural:
            p = _PAREN.match(text, pos)
            if p:
                pos = p.end()
        s = _SEP.match(text, pos)
        if not s or (not plural and "/" not in s.group()):
            break
        nxt = _NUM.match(text, s.end())
        if not nxt or not _valid(kind, nxt.group()):
            break
        pos = s.end()
    return out, end


def _attribution(text: str, start: int, markers: list[tuple[str, re.Pattern]]) -> str:
    """The work named last before ``start`` in its paragraph (``"thesis"`` when none is)."""
    lo = max(0, start - WINDOW)
    context = text[lo:start]
    blank = list(re.finditer(r"\n[ \t#*>|-]*\n", context))
    if blank:
        context = context[blank[-1].end():]
    best, where = "thesis", -1
    for work, pattern in markers:
        for m in pattern.finditer(context):
            if m.start() > where:
                best, where = work, m.start()
    return best


def _markers() -> list[tuple[str, re.Pattern]]:
    marks = [("thesis", re.compile(THESIS, re.IGNORECASE))]
    marks += [(work, re.compile(pattern)) for work, pattern in WORKS.items()]
    return marks


def citations_in(text: str, path: str = "") -> list[Citation]:
    """Every citation in ``text``, in order."""
    markers = _markers()
    out = []
    for m in _KW_RE.finditer(text):
        kind, plural = _KW[m.group(1).lower()]
        line = text.count("\n", 0, m.start()) + 1
        work = _attribution(text, m.start(), markers)
        for number in _numbers(text, m.end(), plural, kind):
            out.append(Citation(path, line, kind, number, work))
    return out


#: Markdown that is not prose: fenced blocks, code spans, links, headings, HTML tags.
_PROTECTED = re.compile(r"^```.*?^```[^\n]*$|`[^`\n]*`|!?\[[^\]\n]*\]\([^)\n]*\)|^#{1,6} [^\n]*$|<[^>\n]+>",
                        re.MULTILINE | re.DOTALL)
#: Pages whose thesis citations are links to their entries (:func:`linked`), with the link target.
LINKED = {"README.md": "docs/references.md"}


def linked(text: str, target: str = "references.md") -> str:
    """``text`` with every thesis citation in its prose made a link to its entry in references.md
    (``[Table 11](references.md#table-11)``; a list or range links to its first number)."""
    anchors = reference_entries()[0]
    markers = _markers()
    protected = [m.span() for m in _PROTECTED.finditer(text)]
    out, last = [], 0
    for m in _KW_RE.finditer(text):
        if m.start() < last or any(a <= m.start() < b for a, b in protected):
            continue
        kind, plural = _KW[m.group(1).lower()]
        numbers, end = _number_list(text, m.end(), plural, kind)
        if not numbers or _attribution(text, m.start(), markers) != "thesis":
            continue
        ref = anchor(kind, numbers[0])
        if ref not in anchors or any(m.start() < a < end for a, _ in protected):
            continue
        out += [text[last:m.start()], f"[{text[m.start():end]}]({target}#{ref})"]
        last = end
    return "".join(out) + text[last:]


#: Pages generated from text in the code, which their generator writes as it is.
GENERATED = {"references.md", "model-files.md"}


def linked_pages(root: Path = ROOT) -> dict[Path, str]:
    """The Markdown pages of ``docs/`` (but references.md and the generated model-files.md) and the
    README, with their link target."""
    pages = {f: "references.md" for f in sorted((root / "docs").glob("*.md")) if f.name not in GENERATED}
    pages.update({root / name: target for name, target in LINKED.items()})
    return pages


def repository_files(root: Path = ROOT) -> list[Path]:
    """The text files scanned: under ``SCANNED``, suffix in ``SUFFIXES``, not ``EXCLUDED``."""
    files = []
    for name in SCANNED:
        base = root / name
        candidates = [base] if base.is_file() else sorted(base.rglob("*"))
        for f in candidates:
            rel = f.relative_to(root).as_posix()
            if (f.is_file() and f.suffix in SUFFIXES and rel not in EXCLUDED
                    and not SKIPPED_DIRS.intersection(f.relative_to(root).parts)):
                files.append(f)
    return files


def repository_citations(root: Path = ROOT) -> list[Citation]:
    out = []
    for f in repository_files(root):
        try:
            text = f.read_text(encoding="utf-8")
        except UnicodeDecodeError:
            continue
        out.extend(citations_in(text, f.relative_to(root).as_posix()))
    return out


def reference_entries(path: Path = REFERENCES) -> tuple[set[str], dict[str, set[tuple[str, str]]]]:
    """Anchors of references.md, and for each bibliography anchor the numbers its entry cites."""
    text = path.read_text(encoding="utf-8")
    anchors = _ANCHOR.findall(text)
    blocks: dict[str, set[tuple[str, str]]] = {}
    marks = list(_ANCHOR.finditer(text))
    for i, m in enumerate(marks):
        if m.group(1) in WORKS:
            end = marks[i + 1].start() if i + 1 < len(marks) else len(text)
            blocks[m.group(1)] = {(c.kind, c.number) for c in citations_in(text[m.end():end])}
    return set(anchors), blocks


def unresolved(citations: list[Citation], path: Path = REFERENCES) -> list[tuple[Citation, str]]:
    """Citations without an entry, each with the reason."""
    anchors, blocks = reference_entries(path)
    out = []
    for c in citations:
        if c.work == "thesis":
            if c.anchor not in anchors:
                out.append((c, f"no anchor {c.anchor!r} in references.md"))
        elif c.work not in blocks:
            out.append((c, f"no bibliography entry {c.work!r} in references.md"))
        elif (c.kind, c.number) not in blocks[c.work]:
            out.append((c, f"the entry {c.work!r} does not cite {c.kind} {c.number}"))
    return out


def _slug(heading: str) -> str:
    """The anchor a Markdown renderer (GitHub's rule) gives a heading."""
    text = re.sub(r"<[^>]+>", "", heading).strip().lower()
    text = re.sub(r"[^\w\- ]", "", text)
    return text.replace(" ", "-")


def page_anchors(path: Path) -> set[str]:
    """Heading slugs and explicit ``<a id>`` anchors of a Markdown page."""
    text = path.read_text(encoding="utf-8")
    anchors = set(_ANCHOR.findall(text))
    seen: dict[str, int] = {}
    fence = False
    for line in text.splitlines():
        if line.startswith("```"):
            fence = not fence
        m = re.match(r"#{1,6}\s+(.*)", line)
        if m and not fence:
            slug = _slug(m.group(1))
            n = seen.get(slug, 0)
            seen[slug] = n + 1
            anchors.add(slug if n == 0 else f"{slug}-{n}")
    return anchors


def broken_links(path: Path = REFERENCES) -> list[str]:
    """Relative links of ``path`` whose page or anchor does not exist."""
    text = path.read_text(encoding="utf-8")
    out = []
    for target in re.findall(r"\]\(([^)\s]+)\)", text):
        if re.match(r"[a-z]+:", target):
            continue
        page, _, fragment = target.partition("#")
        file = (path.parent / page).resolve() if page else path
        if not file.is_file():
            out.append(f"{target}: no file {page}")
        elif fragment and fragment not in page_anchors(file):
            out.append(f"{target}: no anchor #{fragment} in {file.name}")
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--list", action="store_true", help="print every citation")
    parser.add_argument("--summary", action="store_true", help="print the cited numbers per kind")
    parser.add_argument("--link", action="store_true",
                        help="rewrite the docs pages so that every thesis citation links to its entry")
    args = parser.parse_args(argv)
    if args.link:
        for page, target in linked_pages().items():
            text = page.read_text(encoding="utf-8")
            new = linked(text, target)
            if new != text:
                page.write_text(new, encoding="utf-8")
                print(f"linked {page.relative_to(ROOT)}")
    cites = repository_citations()
    if args.list:
        for c in cites:
            print(f"{c.path}:{c.line}: {c.work} {c.kind} {c.number} -> #{c.anchor}")
    if args.summary:
        per: dict[tuple[str, str], set[str]] = defaultdict(set)
        for c in cites:
            per[(c.work, c.kind)].add(c.number)
        for (work, kind), numbers in sorted(per.items()):
            key = lambda n: [int(x) for x in re.split(r"[.-]", n)]
            print(f"{work} {kind} ({len(numbers)}): {', '.join(sorted(numbers, key=key))}")
    if not REFERENCES.exists():
        print(f"{REFERENCES} is missing", file=sys.stderr)
        return 1
    bad = unresolved(cites)
    for c, why in bad:
        print(f"{c.path}:{c.line}: {c.work} {c.kind} {c.number}: {why}", file=sys.stderr)
    links = broken_links()
    for link in links:
        print(f"docs/references.md: broken link {link}", file=sys.stderr)
    n_files = len({c.path for c in cites})
    print(f"{len(cites)} citations in {n_files} files; {len(bad)} without an entry; "
          f"{len(links)} broken links in references.md", file=sys.stderr)
    return 1 if bad or links else 0


if __name__ == "__main__":
    sys.exit(main())

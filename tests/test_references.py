"""docs/references.md: every citation of the thesis in the repository has an entry there, and no
file cites the thesis by a path outside the repository.

The citation check is ``docs/check_references.py`` (run by the first test); the parser tests below
pin down the citation forms it must read (source: the forms used in avc's docstrings and docs).
"""

from __future__ import annotations

import importlib.util
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def _load_checker():
    spec = importlib.util.spec_from_file_location("check_references",
                                                  ROOT / "docs" / "check_references.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


cr = _load_checker()


def _cited(text):
    return [(c.work, c.kind, c.number) for c in cr.citations_in(text)]


def test_every_citation_has_an_entry():
    """The check script as a user runs it: exit 0, nothing unresolved, no broken link."""
    run = subprocess.run([sys.executable, str(ROOT / "docs" / "check_references.py")], cwd=ROOT,
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    assert run.stderr.strip().endswith("0 without an entry; 0 broken links in references.md")
    # the repository cites the thesis in well over a hundred files (171 when this was written)
    assert len({c.path for c in cr.repository_citations()}) > 100


def test_anchors_are_unique_and_follow_the_scheme():
    anchors = re.findall(r'<a id="([^"]+)"></a>', cr.REFERENCES.read_text(encoding="utf-8"))
    assert len(anchors) == len(set(anchors))
    scheme = re.compile(r"thesis|table-\d+|figure-\d+|eq-\d+-\d+|section-\d+(-\d+)*|ref-[a-z0-9-]+")
    assert [a for a in anchors if not scheme.fullmatch(a)] == []
    # every table and every equation of the thesis has an entry, cited or not (27 tables;
    # eqs. 1.1-1.3, 2.1-2.98, 3.1-3.19)
    expected = ({f"table-{n}" for n in range(1, 28)} | {f"eq-1-{n}" for n in range(1, 4)}
                | {f"eq-2-{n}" for n in range(1, 99)} | {f"eq-3-{n}" for n in range(1, 20)})
    assert expected <= set(anchors)


@pytest.mark.parametrize("text, expected", [
    ("Table 11 and Figure 73", [("thesis", "table", "11"), ("thesis", "figure", "73")]),
    ("eqs. 3.15-3.17", [("thesis", "eq", n) for n in ("3.15", "3.16", "3.17")]),
    ("Tables 15/16", [("thesis", "table", "15"), ("thesis", "table", "16")]),
    ("Tables 5 and 7-10", [("thesis", "table", n) for n in ("5", "7", "8", "9", "10")]),
    ("Sections 2.2.2-2.2.4", [("thesis", "section", n) for n in ("2.2.2", "2.2.3", "2.2.4")]),
    ("Thesis eqs. 2.58-2.59 (condensation), 2.60 (damping), 3.1 (gain)",
     [("thesis", "eq", n) for n in ("2.58", "2.59", "2.60", "3.1")]),
    # a singular keyword takes no list: "2000" is a number of points, "4" a number of modes
    ("Table 11, 2000 points; eq. 3.4, 4 modes", [("thesis", "table", "11"), ("thesis", "eq", "3.4")]),
    ("Chapter 3", [("thesis", "section", "3")]),
    ("TABLE5 = 1; table10.f_hz", []),
    # other works: attributed to the name before the number, compound numbers kept whole
    ("Thesis eqs. 2.66; Craig and Kurdila (2006), Sec. 11.4.",
     [("thesis", "eq", "2.66"), ("ref-craig-kurdila-2006", "section", "11.4")]),
    ("Skogestad, S., Postlethwaite, I. (2005). Multivariable Feedback Control,\n"
     "2nd ed., Section 2.4.3", [("ref-skogestad-postlethwaite-2005", "section", "2.4.3")]),
    ("(Blevins, Formulas for Natural Frequency and Mode Shape, Table 8-1)",
     [("ref-blevins-1979", "table", "8-1")]),
    ("(Ogata, eq. 5-21)", [("ref-ogata", "eq", "5-21")]),
])
def test_citation_forms(text, expected):
    assert _cited(text) == expected


def test_an_unknown_number_is_reported():
    cites = cr.citations_in("see Table 99 and Craig and Kurdila (2006), Sec. 3.1", "x.md")
    reasons = [why for _, why in cr.unresolved(cites)]
    assert len(reasons) == 2
    assert "table-99" in reasons[0] and "does not cite section 3.1" in reasons[1]


_SHARED = re.compile(r"shared[\"']?\s*[/\\,]\s*[\"']?(seed|reference)\b")
#: tests/conftest.py reads the shared reference table when it exists beside the clone
ALLOWED = {"tests/conftest.py"}
#: Files that still name a path outside the repository when this test was written; each must be
#: removed from this set when its mention is replaced by a citation of the thesis (the test
#: fails while an entry here no longer mentions the path).
PENDING: set = set()
_SKIP = {".git", ".venv", "__pycache__", ".pytest_cache", "node_modules", "build", "dist"}


def _files_naming_shared_paths():
    out = set()
    for f in ROOT.rglob("*"):
        rel = f.relative_to(ROOT)
        if not f.is_file() or _SKIP.intersection(rel.parts) or rel.parts[0].endswith(".egg-info"):
            continue
        try:
            text = f.read_text(encoding="utf-8")
        except (UnicodeDecodeError, OSError):
            continue
        if _SHARED.search(text):
            out.add(rel.as_posix())
    return out


def test_no_file_names_a_path_outside_the_repository():
    found = _files_naming_shared_paths()
    assert found - ALLOWED - PENDING == set()
    assert PENDING - found == set(), "fixed: remove these from PENDING"
    # the pattern also catches a path built from parts, as in conftest.py's fallback
    assert _SHARED.search('ROOT.parent / "sha' + 'red" / "reference" / "thesis.toml"')


def test_docs_link_every_thesis_citation():
    """Every thesis citation in the prose of docs/*.md and the README is a link to its entry
    (``python docs/check_references.py --link`` makes them); code, headings and links are left."""
    unlinked = {}
    for page, target in cr.linked_pages().items():
        text = page.read_text(encoding="utf-8")
        fixed = cr.linked(text, target)
        if fixed != text:
            unlinked[page.relative_to(ROOT).as_posix()] = fixed.count("](") - text.count("](")
    assert not unlinked, f"run python docs/check_references.py --link: {unlinked}"


def test_linking_leaves_code_and_headings():
    text = ("## Table 11 heading\n\nSee Table 11 and `Table 11` and [Table 11](x.md), "
            "eqs. 2.76-2.78 (the metrics).\n\n```\nTable 11\n```\n")
    out = cr.linked(text)
    assert out.count("references.md#table-11") == 1
    assert "[eqs. 2.76-2.78](references.md#eq-2-76) (the metrics)" in out
    assert out.startswith("## Table 11 heading") and "```\nTable 11\n```" in out
    other = "Chopra (2012), Table 3.2 and Section 3.2.5"
    assert cr.linked(other) == other                                   # another book: unchanged

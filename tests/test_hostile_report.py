"""Hostile names in reports (issue 16, item 2): no script runs in report.html, no markup leaks.

The page is opened in headless Chromium (Debian package ``chromium``, installed by the README's
test command), which runs whatever the page would run in a user's browser; ``--dump-dom`` gives
the document after its scripts.  Each payload would, if it ran, set the title to a word that
appears only once the script has joined its halves (``'p' + 'wned'``), so the word in the DOM
is proof that a script ran.  A control page with a real script shows the witness works.  The DOM
Chromium built is also read back: no script, frame or SVG element, no event-handler attribute,
links only to files of the report's folder, images only as PNG data.
"""

from __future__ import annotations

import html.parser
import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

from hypothesis import given, settings
from hypothesis import strategies as st

from avc.report.document import Report

ROOT = Path(__file__).resolve().parent.parent
JS = "document.title='p'+'wned'"
PAYLOADS = [
    f"<script>{JS}</script>",
    f"<img src=x onerror=\"{JS}\">",
    f"<svg onload=\"{JS}\"></svg>",
    f"[x](a\"onmouseover=\"{JS})",
    f"[x](javascript:{JS})",
    f"[x](<javascript:{JS}>)",
    f"\"><img src=x onerror={JS}>",
    f"`</code><script>{JS}</script>`",
    f"</title><script>{JS}</script>",
    f"&lt;script&gt;{JS}&lt;/script&gt;",
    f"![x](x\" onerror=\"{JS})",
    f"<a href=\"javascript:{JS}\">y</a>",
    f"| cell | <iframe src=javascript:{JS}>",
]


def chromium() -> str:
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    assert exe, "headless Chromium is needed: apt-get install -y chromium (the README's test command)"
    return exe


def dump_dom(page: Path, profile: Path) -> str:
    """The DOM of ``page`` after Chromium ran it (2 s of virtual time for load and error events)."""
    r = subprocess.run([chromium(), "--headless", "--no-sandbox", "--disable-gpu",
                        "--disable-background-networking", "--disable-component-update", "--disable-sync",
                        "--no-first-run", f"--user-data-dir={profile}", "--virtual-time-budget=2000",
                        "--dump-dom", page.as_uri()], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and "<html" in r.stdout, r.stderr[-2000:]
    return r.stdout


class _Dom(html.parser.HTMLParser):
    def __init__(self):
        super().__init__()
        self.tags, self.attrs = [], []

    def handle_starttag(self, tag, attrs):
        self.tags.append(tag)
        self.attrs += [(tag, k, v or "") for k, v in attrs]


def assert_inert(dom: str):
    """Nothing in the DOM ran or could run, and no link leaves the report's folder."""
    assert "pwned" not in dom, "a script ran"
    parsed = _Dom()
    parsed.feed(dom)
    assert not {"script", "iframe", "object", "embed", "svg", "math", "form", "base"} & set(parsed.tags)
    for tag, name, value in parsed.attrs:
        assert not name.startswith("on"), (tag, name, value)
        if name == "href":
            assert re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9._-]*", value), value
        if name == "src":
            assert value.startswith("data:image/png;base64,"), value[:60]


def assert_markdown_inert(md: str):
    """report.md rendered by the most permissive viewer (raw HTML on, any link scheme) still has
    no tag avc did not write and no link or image outside the folder."""
    from markdown_it import MarkdownIt
    viewer = MarkdownIt("commonmark", {"html": True}).enable("table")
    viewer.validateLink = lambda url: True
    out = viewer.render(md)
    allowed = {"h1", "h2", "h3", "h4", "p", "code", "pre", "strong", "em", "a", "img", "table", "thead",
               "tbody", "tr", "th", "td"}
    assert set(re.findall(r"<\s*([a-zA-Z0-9]+)", out)) <= allowed, out[:2000]
    for target in re.findall(r'(?:href|src)="([^"]*)"', out):
        assert re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9._-]*", target), target


def test_the_witness_sees_a_script_that_runs(tmp_path):
    """Control: the same harness on a page with a real script finds the word."""
    page = tmp_path / "control.html"
    page.write_text(f"<!DOCTYPE html><html><head><title>t</title></head><body>"
                    f"<img src=x onerror=\"{JS}\"></body></html>")
    assert "<title>pwned</title>" in dump_dom(page, tmp_path / "profile")


def _png(path: Path):
    from avc.plots import pyplot
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(2, 1))
    ax.plot([0, 1])
    fig.savefig(path, format="png")
    plt.close(fig)


def test_every_block_with_hostile_text_is_inert(tmp_path):
    """Title, headings, paragraphs, table cells, figure caption and code block each hold every
    payload: the page runs nothing, and the payloads are shown as text."""
    _png(tmp_path / "fig.png")
    rep = Report(" ".join(PAYLOADS[:3]))
    for p in PAYLOADS:
        rep.heading(p)
        rep.paragraph(f"Model `{p}` from `x.toml`: {p} and **{p}**")
        rep.table(["name", p], [[p, f"`{p}`"], ["[ok](fig.png)", p]])
        rep.figure("fig.png", p)
        rep.code(p)
    page = tmp_path / "report.html"
    page.write_text(rep.html(tmp_path))
    dom = dump_dom(page, tmp_path / "profile")
    assert_inert(dom)
    assert "&lt;script&gt;document.title" in dom           # shown, not dropped
    assert '<a href="fig.png">ok</a>' in dom                 # avc's own links still work
    assert_markdown_inert(rep.markdown())


@settings(max_examples=200, deadline=None)
@given(st.lists(st.sampled_from(list("<>\"'`[]()!*_|&#;:=/\\ \n-+1.") + ["javascript", "on", "script",
                                                                           "img", "a", "fig.png"]),
                max_size=30).map("".join))
def test_report_markdown_never_makes_html_or_foreign_links(text):
    """Property: whatever the text, in a title, heading, paragraph or table cell, the Markdown
    avc writes, even rendered with raw HTML on, holds no tag avc did not write and no link but
    to a plain file name."""
    rep = Report(text)
    rep.heading(text)
    rep.paragraph(text)
    rep.table(["a", text], [[text, "`" + text + "`"]])
    assert_markdown_inert(rep.markdown())


def test_a_real_run_with_hostile_names_is_inert(tmp_path):
    """``avc run`` on a model whose file name, model name, description and --set values are
    hostile (a model without electrodes: the FRF step fails with a message that quotes them):
    report.html runs nothing in Chromium and report.md holds no raw HTML."""
    name = 'evil"><img src=x onerror=document.title=1>[x](javascript:alert(1))'
    model = tmp_path / "a[b](javascript:x)<i>.toml"
    text = (ROOT / "models" / "aluminium_plate.toml").read_text()
    model.write_text(text.replace('name = "aluminium_plate"',
                                  f"name = {json.dumps(name + PAYLOADS[1])}\ndescription = "
                                  f"{json.dumps(PAYLOADS[0])}"))
    out = tmp_path / "report"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    r = subprocess.run([sys.executable, "-m", "avc", "run", str(model), "--quick", "--quiet", "--out", str(out),
                        "--set", "modal.modes=3", "--set", "run.mode_pictures=1",
                        "--set", f"model.description={PAYLOADS[2]}"],
                       cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
    assert r.returncode == 2, r.stderr                       # the FRF step needs electrodes
    assert_inert(dump_dom(out / "report.html", tmp_path / "profile"))
    md = (out / "report.md").read_text()
    assert_markdown_inert(md)
    assert "onerror" in md                                    # the name is there, as text

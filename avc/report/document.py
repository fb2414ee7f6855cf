"""A small report model written twice: Markdown and a self-contained HTML page.

A :class:`Report` is a list of blocks (headings, paragraphs, tables, figures, code).  Text may
use ``code`` spans, ``**bold**``, ``*italic*`` and ``[links](file)`` to a file of the report's
folder; nothing else is markup.  Because report text mixes avc's words with names, notes, paths
and messages from the user's files, every text is parsed by a CommonMark parser (markdown-it-py)
and written back with everything but those few constructs escaped: raw HTML, images inside text,
links to anything but a plain local file name (``javascript:``, ``https:``, ``../x``), headings
or lists started by a name all come out as literal text.  The HTML page is that Markdown
rendered by the same parser with raw HTML disabled (so every attribute is escaped by it), figures
embedded as ``data:`` URIs, and a content-security policy that forbids scripts.

References
----------
CommonMark Spec 0.31 (backslash escapes of ASCII punctuation, code spans, link destinations);
markdown-it-py (https://markdown-it-py.readthedocs.io).
"""

from __future__ import annotations

import base64
import html
import re
from dataclasses import dataclass, field
from pathlib import Path

from markdown_it import MarkdownIt

_CSS = ("body{font-family:sans-serif;max-width:60em;margin:2em auto;padding:0 1em;line-height:1.4}"
        "table{border-collapse:collapse;margin:.5em 0}td,th{border:1px solid #bbb;padding:.2em .5em;"
        "text-align:right}th{background:#eee}img{max-width:100%}pre{background:#f4f4f4;padding:.5em;"
        "overflow-x:auto}")
#: no script of any origin, images only from the page itself
_CSP = "default-src 'none'; img-src data:; style-src 'unsafe-inline'"
#: a link target or figure of the report: a plain file name of its folder
_LOCAL = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]*\Z")
#: characters escaped in text (CommonMark: any ASCII punctuation may be backslash-escaped); an
#: underscore between two letters or digits cannot delimit emphasis and is left alone
_SPECIAL = re.compile(r"([\\`*\[\]<>&|~]|(?<![A-Za-z0-9])_|_(?![A-Za-z0-9]))")


def _parser() -> MarkdownIt:
    md = MarkdownIt("commonmark", {"html": False, "linkify": False, "typographer": False})
    md.enable("table")
    md.validateLink = lambda url: bool(_LOCAL.match(url))
    return md


_MD = _parser()
_INLINE = _parser().disable(["image", "entity"])      # an image or "&lt;" in text stays text


def escape(text) -> str:
    """``text`` as literal Markdown text: every markup character backslash-escaped, one line."""
    return _SPECIAL.sub(r"\\\1", re.sub(r"\s", " ", str(text)))


def code_span(text, table=False) -> str:
    """``text`` as a Markdown code span whatever backticks it holds (CommonMark 6.1); in a table
    cell its pipes are escaped (GFM tables split cells before code spans)."""
    text = re.sub(r"\s", " ", str(text))
    fence = "`" * (max((len(m) for m in re.findall(r"`+", text)), default=0) + 1)
    pad = " " if text.startswith("`") or text.endswith("`") or not text.strip() else ""
    if table:
        text = text.replace("|", "\\|")
    return f"{fence}{pad}{text}{pad}{fence}"


def inline(text, table=False) -> str:
    """``text`` with its code spans, bold, italic and local links kept, everything else literal.

    >>> inline('Model `x` from [a](fit.json), not [b](javascript:alert(1)) or <script>')
    'Model `x` from [a](fit.json), not \\\\[b\\\\](javascript:alert(1)) or \\\\<script\\\\>'
    """
    tokens = _INLINE.parseInline(str(text))
    out, links = [], []
    for tok in tokens[0].children if tokens else []:
        kind = tok.type
        if kind in ("text", "text_special"):
            out.append(escape(tok.content))
        elif kind == "code_inline":
            out.append(code_span(tok.content, table))
        elif kind in ("strong_open", "strong_close"):
            out.append("**")
        elif kind in ("em_open", "em_close"):
            out.append("*")
        elif kind == "link_open":
            links.append(tok.attrGet("href"))
            out.append("[")
        elif kind == "link_close":
            out.append(f"]({links.pop()})")
        elif kind in ("softbreak", "hardbreak"):
            out.append(" ")
    return "".join(out).strip()


def _paragraph(line) -> str:
    """A paragraph line that cannot start a list or underline a heading."""
    if re.match(r"[-+=#]", line):
        line = "\\" + line
    return re.sub(r"^(\d+)([.)])", r"\1\\\2", line)


@dataclass
class Report:
    """Blocks of a report; :meth:`markdown` and :meth:`html` render them."""

    title: str
    blocks: list = field(default_factory=list)

    def heading(self, text, level=2):
        self.blocks.append(("heading", level, text))

    def paragraph(self, text):
        self.blocks.append(("paragraph", text))

    def table(self, headers, rows):
        self.blocks.append(("table", list(headers), [[str(c) for c in r] for r in rows]))

    def figure(self, filename, caption):
        if not _LOCAL.match(str(filename)):
            raise ValueError(f"a figure is a file of the report's folder, got {filename!r}")
        self.blocks.append(("figure", filename, caption))

    def code(self, text):
        self.blocks.append(("code", text))

    def figures(self) -> list:
        """File names of every figure, in order."""
        return [b[1] for b in self.blocks if b[0] == "figure"]

    def markdown(self) -> str:
        """The report as Markdown: only avc's own markup is markup (:func:`inline`)."""
        lines = [f"# {escape(self.title)}", ""]
        for block in self.blocks:
            kind = block[0]
            if kind == "heading":
                lines += ["#" * block[1] + " " + inline(block[2]), ""]
            elif kind == "paragraph":
                lines += [_paragraph(inline(block[1])), ""]
            elif kind == "table":
                lines += [_md_row(block[1]), "|" + "---|" * len(block[1])]
                lines += [_md_row(r) for r in block[2]] + [""]
            elif kind == "figure":
                lines += [f"![{escape(block[2])}]({block[1]})", "", f"*{inline(block[2])}*", ""]
            else:
                text = block[1].rstrip("\n")
                fence = "`" * max(3, max((len(m) for m in re.findall(r"`+", text)), default=0) + 1)
                lines += [fence, text, fence, ""]
        return "\n".join(lines)

    def html(self, folder) -> str:
        """The page: :meth:`markdown` rendered with raw HTML disabled, every figure in ``folder``
        embedded as a data URI."""
        folder = Path(folder)
        env = {"folder": folder}
        body = _renderer().render(self.markdown(), env)
        return "\n".join([
            "<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
            f'<meta http-equiv="Content-Security-Policy" content="{_CSP}">',
            f"<title>{html.escape(self.title)}</title><style>{_CSS}</style></head><body>",
            body, "</body></html>"]) + "\n"


def _md_row(cells) -> str:
    return "| " + " | ".join(inline(c, table=True) or " " for c in cells) + " |"


def _renderer() -> MarkdownIt:
    md = _parser()
    default = md.renderer.rules["image"]

    def image(renderer, tokens, idx, options, env):
        tok = tokens[idx]
        name = tok.attrGet("src")
        data = base64.b64encode((env["folder"] / name).read_bytes()).decode("ascii")
        tok.attrSet("src", f"data:image/png;base64,{data}")
        tok.attrSet("title", name)
        return default(tokens, idx, options, env)

    md.add_render_rule("image", image)
    return md

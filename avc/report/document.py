"""A small report model written twice: Markdown and a self-contained HTML page.

A :class:`Report` is a list of blocks (headings, paragraphs, tables, figures, code). Markdown
names the figure files beside it; HTML embeds them as ``data:`` URIs, so ``report.html`` opens
alone. Paragraph text may use ``code`` spans and ``**bold**``; nothing else is interpreted.
"""

from __future__ import annotations

import base64
import html
import re
from dataclasses import dataclass, field
from pathlib import Path

_CSS = ("body{font-family:sans-serif;max-width:60em;margin:2em auto;padding:0 1em;line-height:1.4}"
        "table{border-collapse:collapse;margin:.5em 0}td,th{border:1px solid #bbb;padding:.2em .5em;"
        "text-align:right}th{background:#eee}img{max-width:100%}pre{background:#f4f4f4;padding:.5em;"
        "overflow-x:auto}.failed{color:#a00}.skipped{color:#a60}")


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
        self.blocks.append(("figure", filename, caption))

    def code(self, text):
        self.blocks.append(("code", text))

    def figures(self) -> list:
        """File names of every figure, in order."""
        return [b[1] for b in self.blocks if b[0] == "figure"]

    def markdown(self) -> str:
        lines = [f"# {self.title}", ""]
        for block in self.blocks:
            kind = block[0]
            if kind == "heading":
                lines += ["#" * block[1] + " " + block[2], ""]
            elif kind == "paragraph":
                lines += [block[1], ""]
            elif kind == "table":
                lines += [_md_row(block[1]), "|" + "---|" * len(block[1])]
                lines += [_md_row(r) for r in block[2]] + [""]
            elif kind == "figure":
                lines += [f"![{block[2]}]({block[1]})", "", f"*{block[2]}*", ""]
            else:
                lines += ["```", block[1].rstrip("\n"), "```", ""]
        return "\n".join(lines)

    def html(self, folder) -> str:
        """The page, with every figure in ``folder`` embedded as a data URI."""
        folder = Path(folder)
        parts = ["<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
                 f"<title>{html.escape(self.title)}</title><style>{_CSS}</style></head><body>",
                 f"<h1>{html.escape(self.title)}</h1>"]
        for block in self.blocks:
            kind = block[0]
            if kind == "heading":
                parts.append(f"<h{block[1]}>{_inline(block[2])}</h{block[1]}>")
            elif kind == "paragraph":
                parts.append(f"<p>{_inline(block[1])}</p>")
            elif kind == "table":
                head = "".join(f"<th>{_inline(h)}</th>" for h in block[1])
                body = "".join("<tr>" + "".join(f"<td>{_inline(c)}</td>" for c in r) + "</tr>"
                               for r in block[2])
                parts.append(f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>")
            elif kind == "figure":
                data = base64.b64encode((folder / block[1]).read_bytes()).decode("ascii")
                parts.append(f'<figure><img src="data:image/png;base64,{data}" '
                             f'alt="{html.escape(block[2])}" title="{html.escape(block[1])}">'
                             f"<figcaption>{_inline(block[2])}</figcaption></figure>")
            else:
                parts.append(f"<pre>{html.escape(block[1])}</pre>")
        parts.append("</body></html>")
        return "\n".join(parts) + "\n"


def _md_row(cells) -> str:
    return "| " + " | ".join(str(c).replace("|", "\\|") for c in cells) + " |"


def _inline(text) -> str:
    """HTML of a text with ``code`` spans, **bold** and [links](target) to files."""
    out = html.escape(str(text), quote=False)
    out = re.sub(r"`([^`]+)`", r"<code>\1</code>", out)
    out = re.sub(r"\*\*([^*]+)\*\*", r"<strong>\1</strong>", out)
    return re.sub(r"\[([^\]]+)\]\(([^)\s]+)\)", r'<a href="\2">\1</a>', out)

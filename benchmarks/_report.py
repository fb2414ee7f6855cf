"""Write a benchmark's table into its own section of ``docs/benchmarks.md``.

Each benchmark owns one section, delimited by HTML comments, so that
benchmarks run separately never overwrite each other's results::

    <!-- BEGIN name -->
    ...
    <!-- END name -->
"""

from __future__ import annotations

import os
import platform
import re
import time
from pathlib import Path

from avc.io.files import atomic_write

DOC = Path(__file__).resolve().parent.parent / "docs" / "benchmarks.md"
HEADER = """# Benchmarks

Every figure here was measured by a script in `benchmarks/` on the project's
2-core machine; every speed figure is given beside a baseline measured in the
same run. Each section says which script wrote it and when. Re-run a script
to refresh its section: `python -m benchmarks.NAME`.
"""


def machine() -> str:
    return f"{platform.python_implementation()} {platform.python_version()}, {os.cpu_count()} cores, {platform.machine()}"


def write_section(name: str, title: str, body: str, doc: Path = DOC) -> None:
    """Replace (or append) section ``name`` of the benchmarks page."""
    stamp = time.strftime("%Y-%m-%d")
    block = (f"<!-- BEGIN {name} -->\n## {title}\n\n"
             f"_Written by `benchmarks/{name}.py` on {stamp} ({machine()})._\n\n"
             f"{body.strip()}\n<!-- END {name} -->")
    block = _linked(block)
    text = doc.read_text(encoding="utf-8") if doc.exists() else HEADER
    pattern = re.compile(rf"<!-- BEGIN {re.escape(name)} -->.*?<!-- END {re.escape(name)} -->", re.S)
    if pattern.search(text):
        text = pattern.sub(lambda _m: block, text)
    else:
        text = text.rstrip() + "\n\n" + block + "\n"
    atomic_write(doc, text if text.endswith("\n") else text + "\n")


def _linked(text: str) -> str:
    """``text`` with its thesis citations linked to docs/references.md, as every docs page is
    (``docs/check_references.py``)."""
    import sys
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "docs"))
    from check_references import linked
    return linked(text)


def table(headers, rows) -> str:
    """A Markdown table from a header list and rows of already formatted cells."""
    line = "| " + " | ".join(headers) + " |"
    sep = "|" + "|".join("---" for _ in headers) + "|"
    body = ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join([line, sep, *body])


def best_time(fn, repeat=3, number=1) -> float:
    """Best wall time of ``repeat`` runs of ``number`` calls of ``fn``, in seconds."""
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        best = min(best, (time.perf_counter() - t0) / number)
    return best

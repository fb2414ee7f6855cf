"""Every ``avc`` command line in the docs is one the command line accepts as written (issue 18).

The command lines are those of the ``bash``/``sh``/unlabelled code blocks of README.md and
docs/*.md (continuation lines joined, comments dropped, ``&&`` chains split). Synopsis lines keep
their optional parts in brackets: ``[--json]`` is dropped and ``unit|inverse`` takes its first
alternative, so both the synopsis and its plainest form are checked. The parser must accept each
line without a deprecation warning: the docs use the current spelling. The commands of
getting-started and the README are also run as written, in a fresh clone (tests/test_readme.py).
"""

from __future__ import annotations

import argparse
import re
import shlex
from pathlib import Path

import pytest

from avc.cli import build_parser

ROOT = Path(__file__).resolve().parent.parent
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
SHELL = {"bash", "sh", "console", "shell", ""}


def blocks(text: str) -> list[tuple[str, str]]:
    """``(language, body)`` of every fenced code block, in order."""
    out, lang, body = [], None, []
    for line in text.splitlines():
        if line.startswith("```"):
            if lang is None:
                lang, body = line[3:].strip(), []
            else:
                out.append((lang, "\n".join(body)))
                lang = None
        elif lang is not None:
            body.append(line)
    return out


def command_lines(text: str) -> list[str]:
    """The ``avc ...`` command lines of the shell code blocks of a Markdown page."""
    out = []
    for lang, body in blocks(text):
        if lang not in SHELL:
            continue
        joined = re.sub(r"\\\n\s*", " ", body)
        for line in joined.splitlines():
            line = line.strip().removeprefix("$ ")
            line = re.sub(r"\s+#.*$", "", line)
            for part in line.split("&&"):
                part = part.strip()
                if part.startswith("avc "):
                    out.append(part)
    return out


def plain(line: str) -> list[str]:
    """argv of a synopsis line: optional ``[...]`` parts dropped, ``a|b`` -> ``a``."""
    while True:
        stripped = re.sub(r"\s*\[[^\[\]]*\]", "", line)
        if stripped == line:
            break
        line = stripped
    words = shlex.split(line)[1:]
    return [w.split("|")[0] if "|" in w and not w.startswith("-") or re.match(r"^[^=]*\|", w) else w
            for w in words]


CASES = [(page.relative_to(ROOT).as_posix(), line) for page in PAGES
         for line in command_lines(page.read_text(encoding="utf-8"))]


def test_the_docs_have_command_lines():
    pages = {p for p, _ in CASES}
    assert len(CASES) >= 20 and {"README.md", "docs/getting-started.md"} <= pages


@pytest.mark.parametrize("page,line", CASES, ids=[f"{p}:{i}" for i, (p, _) in enumerate(CASES)])
def test_command_line_parses(page, line, capsys):
    parser = build_parser()
    try:
        args = parser.parse_args(plain(line))
    except SystemExit as exc:
        err = capsys.readouterr().err
        pytest.fail(f"{page}: `{line}` is refused by the command line ({exc.code}): {err.strip()}")
    err = capsys.readouterr().err
    assert "deprecated" not in err, f"{page}: `{line}` uses a deprecated spelling: {err.strip()}"
    known = args._parser._option_string_actions        # the subcommand's options, optional ones too
    for option in re.findall(r"(?<![\w-])(--?[a-z][\w-]*)", line):
        action = known.get(option)
        assert action is not None, f"{page}: `{line}`: avc {args.command} has no option {option}"
        assert action.help != argparse.SUPPRESS, f"{page}: `{line}`: {option} is a deprecated spelling"


#: A command line that names a placeholder (SYSTEM, MODEL, ...), an optional part or an ellipsis is a
#: synopsis; the others are examples, run as written.
SYNOPSIS = re.compile(r"\b[A-Z][A-Z_]{2,}\b|\[|\.\.\.|<")
#: Run in a fresh clone, with their quoted numbers, by tests/test_readme.py.
RUN_ELSEWHERE = {"README.md", "docs/getting-started.md"}
EXAMPLES = [(page.relative_to(ROOT).as_posix(), [line for line in command_lines(page.read_text(encoding="utf-8"))
                                                 if not SYNOPSIS.search(line)]) for page in PAGES]
EXAMPLES = [(page, lines) for page, lines in EXAMPLES if lines and page not in RUN_ELSEWHERE]


def test_there_are_examples_to_run():
    assert {"docs/systems.md", "docs/simulate.md", "docs/gap.md"} <= {page for page, _ in EXAMPLES}


@pytest.mark.slow
@pytest.mark.parametrize("page,lines", EXAMPLES, ids=[page for page, _ in EXAMPLES])
def test_the_example_command_lines_run_as_written(page, lines, tmp_path):
    """Every example command line of a page (not a synopsis) runs as written, in order, through the
    `avc` console script in a folder of its own whose `models` is the repository's: exit 0, no traceback,
    and every file it names with -o/--out written."""
    import os
    import subprocess
    import sys
    (tmp_path / "models").symlink_to(ROOT / "models")
    avc = Path(sys.executable).with_name("avc")
    prefix = [str(avc)] if avc.exists() else [sys.executable, "-m", "avc"]
    env = {**os.environ, "AVC_QUIET": "1"}
    for line in lines:
        argv = shlex.split(line)[1:]
        r = subprocess.run(prefix + argv, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=1200)
        assert r.returncode == 0 and "Traceback" not in r.stderr, (line, r.stderr[-2000:])
        for flag in ("-o", "--out"):
            if flag in argv:
                assert (tmp_path / argv[argv.index(flag) + 1]).exists(), (line, flag)

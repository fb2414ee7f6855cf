"""The README's two commands, as a new user runs them (issue 10, item 5).

The slow test clones the repository's HEAD into a temporary folder, makes a virtual environment
with the system's site packages (the dependencies are installed there already), runs the README's
install command and then its ``avc run`` command in the clone, and opens the report.  The other
test checks that ``.ci/run`` runs exactly the README's test command (which is not run here: it
would run this suite recursively).
"""

from __future__ import annotations

import json
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def readme_commands() -> tuple[str, str, str]:
    """(install command, run command, test command) from the README's first two ``bash`` blocks."""
    blocks = re.findall(r"```bash\n(.*?)```", (ROOT / "README.md").read_text(encoding="utf-8"), re.S)
    assert len(blocks) >= 2, "README.md should hold the two commands in ```bash blocks"
    first = [part.strip() for part in blocks[0].strip().split("&&")]
    install = next(p for p in first if " pip install " in f" {p} ")
    run = next(p for p in first if p.startswith("avc run"))
    return install, run, blocks[1].strip()


def _commands_of(script: str) -> list[str]:
    return [line.strip() for line in script.splitlines()
            if line.strip() and not line.lstrip().startswith("#")]


def test_ci_runs_exactly_the_readme_test_command():
    """.ci/run: strict mode, change to the repository root, then the README's test command, nothing else."""
    _, _, test_command = readme_commands()
    assert "pytest" in test_command and "pip install" in test_command
    lines = _commands_of((ROOT / ".ci" / "run").read_text(encoding="utf-8"))
    assert lines[0] == "set -euo pipefail"
    assert lines[1] == 'cd "$(dirname "$0")/.."'
    assert lines[2:] == [test_command]


def _links(text: str, pattern: str) -> list[str]:
    """Relative file targets of ``pattern`` matches (no URLs, no anchors, no data URIs)."""
    out = []
    for target in re.findall(pattern, text):
        target = target.split("#")[0].strip()
        if target and not re.match(r"^[a-z][a-z0-9+.-]*:", target, re.I):
            out.append(target)
    return out


def check_report(folder: Path) -> list[str]:
    """Open a report folder: report.md exists, every file it (and report.html) names exists,
    results.json parses.  Returns the files named."""
    md = (folder / "report.md").read_text(encoding="utf-8")
    named = _links(md, r"!?\[[^\]]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")
    html = folder / "report.html"
    if html.exists():
        named += _links(html.read_text(encoding="utf-8"), r"(?:src|href)=\"([^\"]+)\"")
    missing = sorted({n for n in named if not (folder / n).is_file()})
    assert not missing, f"the report names files that do not exist: {missing}"
    json.loads((folder / "results.json").read_text(encoding="utf-8"))
    return named


def _sh(command: str, cwd: Path, env: dict, timeout: float) -> subprocess.CompletedProcess:
    r = subprocess.run(["bash", "-c", command], cwd=cwd, env=env, capture_output=True, text=True,
                       timeout=timeout)
    assert r.returncode == 0, f"`{command}` failed ({r.returncode}):\n{r.stdout[-3000:]}\n{r.stderr[-3000:]}"
    return r


@pytest.fixture(scope="module")
def fresh_clone(tmp_path_factory):
    """git clone HEAD into a temporary folder; a venv with the system's site packages; the README's
    install command run in the clone. Returns ``(clone, env)``."""
    install, _, _ = readme_commands()
    assert install == "python -m pip install -e ."
    tmp = tmp_path_factory.mktemp("fresh")
    clone, venv = tmp / "clone", tmp / "venv"
    subprocess.run(["git", "clone", "--quiet", "--no-hardlinks", str(ROOT), str(clone)], check=True,
                   timeout=300)
    subprocess.run([sys.executable, "-m", "venv", "--system-site-packages", str(venv)], check=True, timeout=300)
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV")}
    env.update(PATH=f"{venv / 'bin'}{os.pathsep}{env.get('PATH', '')}", VIRTUAL_ENV=str(venv), MPLBACKEND="Agg")
    _sh(install, clone, env, timeout=900)
    where = _sh("cd / && python -c 'import avc; print(avc.__file__)'", clone, env, timeout=120).stdout.strip()
    assert Path(where).resolve().is_relative_to(clone.resolve()), f"avc imported from {where}, not the clone"
    return clone, env


@pytest.mark.slow
def test_readme_commands_from_a_fresh_clone(fresh_clone):
    """The README's ``avc run --out report`` in the fresh clone; the report opens."""
    clone, env = fresh_clone
    _, run, _ = readme_commands()
    assert run.startswith("avc run")
    _sh(run, clone, env, timeout=1800)
    out = shlex.split(run)[shlex.split(run).index("--out") + 1]
    named = check_report(clone / out)
    assert any(n.endswith(".png") for n in named), f"the report names no figure: {named}"


def getting_started_blocks() -> tuple[str, str]:
    """(the "A few single commands" bash block, the "A first script" python block)."""
    text = (ROOT / "docs" / "getting-started.md").read_text(encoding="utf-8")
    commands = re.search(r"## A few single commands\n.*?```bash\n(.*?)```", text, re.S).group(1)
    script = re.search(r"## A first script\n.*?```python\n(.*?)```", text, re.S).group(1)
    return commands, script


def quoted_numbers(script: str) -> list[tuple[int, list[str]]]:
    """``(index of the print, numbers quoted)`` for each ``print(...)  # 1.23, 4.5 ...`` line whose
    comment begins with the numbers the print shows (as the page quotes them)."""
    out, k = [], -1
    for line in script.splitlines():
        if line.startswith("print("):
            k += 1
            m = re.search(r"#\s*([-+\d.][-+\d., e]*)", line)
            if m:
                out.append((k, re.findall(r"[-+]?\d+(?:\.\d+)?(?:e[-+]?\d+)?", m.group(1))))
    return out


def test_quoted_numbers_are_found():
    _, script = getting_started_blocks()
    quoted = dict(quoted_numbers(script))
    assert quoted[0] == ["5733"] and quoted[1] == ["98.45", "525.81", "1407.58"]


@pytest.mark.slow
def test_getting_started_as_written(fresh_clone):
    """docs/getting-started.md's single commands, then its first script, in the fresh clone as written;
    every number a comment quotes from the script's output is what the script prints (to the digits
    quoted)."""
    clone, env = fresh_clone
    commands, script = getting_started_blocks()
    work = clone / "gs"
    work.mkdir()
    (work / "models").symlink_to(clone / "models")
    for line in _commands_of(re.sub(r"\\\n\s*", " ", commands)):
        _sh(re.sub(r"\s+#.*$", "", line), work, env, timeout=1200)
    (work / "first.py").write_text(script, encoding="utf-8")
    printed = _sh("python first.py", work, env, timeout=1800).stdout.splitlines()
    for k, numbers in quoted_numbers(script):
        shown = re.findall(r"[-+]?\d+(?:\.\d+)?(?:e[-+]?\d+)?", printed[k])
        for q in numbers:
            digits = len(q.split(".")[1]) if "." in q else 0
            assert any(f"{float(x):.{digits}f}" == f"{float(q):.{digits}f}" for x in shown), \
                f"getting-started quotes {q} for print {k}, which shows {printed[k]!r}"

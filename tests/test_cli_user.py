"""Tests as a user (issue 10, item 5): every subcommand's ``--help`` and its bad-input paths.

The subcommands are discovered from the parser of ``avc.cli`` (nested ones such as
``netlist pd`` included), so a new command is covered as soon as it is registered; a command
without an entry in :data:`BAD_INPUT` makes :func:`test_bad_input` fail.  Each bad-input call runs
``python -m avc`` in a fresh folder, as a user would, and must exit with status 2, print exactly one
line on stderr that names the problem, and leave no file behind.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
from pathlib import Path

import pytest

from avc.cli import build_parser, main, subcommands

ROOT = Path(__file__).resolve().parent.parent
MODEL = str(ROOT / "models" / "thesis_plate.toml")
GAP_DATA = str(ROOT / "tests" / "data" / "gap")

#: Files put in the working folder before each call (malformed on purpose).
FIXTURES = {
    "bad.csv": "freq,re\nabc,def\n",
    "bad.toml": "[model\nname = \n",
    "bad.json": '{"not": json',
    "bad.cir": "* a deck without an output line\nR1 1 0 1k\n",
    "one.csv": "freq_hz,re,im\n100,1,0\n",
    "const.json": '{"num": [2], "den": [1]}',
    "evil.cir": "* t\n* output: out\n.incX /dev/null\nR1 in out 1k\n.end\n",
    "rc.cir": "* rc\n* output: out\nV1 in 0 DC 1\nR1 in out 1k\nC1 out 0 1u\n.end\n",
    "mine/notes.txt": "a folder of the user's\n",
}

#: Per command: (arguments after the command, text the error line must contain).
#: ``{model}`` is a valid model file, ``{gap}`` the folder of the gap tests' manifests; outputs
#: named in the arguments must not appear.
BAD_INPUT = {
    "fit": [(["missing.csv", "--poles", "8", "-o", "fit.json"], "missing.csv"),
            (["bad.csv", "--poles", "8", "-o", "fit.json"], "expected header"),
            (["bad.csv", "--poles", "eight"], "--poles"),
            (["bad.csv", "--set", "nosuch=1"], "--set nosuch"),
            (["one.csv", "--poles", "100"], "--poles"),
            (["one.csv", "--poles", "2", "-o", "mine"], "-o"),
            (["mine", "--poles", "2"], "not a regular file")],
    "modal": [(["missing.toml"], "missing.toml"),
              (["bad.toml"], "not valid TOML"),
              (["{model}", "--set", "section.nx=abc"], "section.nx"),
              (["{model}", "--set", "section.nosuch=1"], "section.nosuch"),
              (["{model}", "--set", "section.nx=3000"], "AVC_MAX_DOFS"),
              (["{model}", "--set", "layers.1.thickness_mm=1e-300"], "layers.1.thickness_mm"),
              (["{model}", "--export", "m.xyz"], "--export"),
              (["{model}", "--plot", "/proc/none/p.png"], "--plot")],
    "static": [(["missing.toml"], "missing.toml"),
               (["{model}", "--volts", "actuator=abc"], "--volts"),
               (["{model}", "--volts", "actuator=nan"], "--volts"),
               (["{model}", "--set", "nosuch.key=1"], "nosuch")],
    "run": [(["missing.toml", "--out", "report"], "missing.toml"),
            (["bad.toml", "--out", "report"], "not valid TOML"),
            (["{model}", "--set", "run.nosuch=1", "--out", "report"], "run.nosuch"),
            (["{model}", "--set", "run.ms_max=0.5", "--out", "report"], "run.ms_max"),
            (["{model}", "--set", "run.points=100000000", "--out", "report"], "AVC_MAX_FRF_POINTS"),
            (["{model}", "--out", "mine"], "not a folder avc wrote")],
    "netlist": [([], "KIND")],
    "netlist pd": [(["-o", "pd.cir", "--kp", "abc"], "--kp"),
                   (["-o", "pd.cir", "--kp", "1", "--cd", "0"], "--cd"),
                   (["-o", "pd.cir", "--set", "nosuch=1"], "--set nosuch"),
                   (["-o", "pd.cir", "--kp", "nan"], "--kp"),
                   (["-o", "pd.cir", "--kp", "1e300"], "outside"),
                   (["-o", "pd.cir", "--kp", "2", "--vendor-model", "/etc/passwd", "--vendor-subckt", "X1"],
                    "/etc/passwd:1"),
                   (["-o", "pd.cir", "--kp", "2", "--vendor-model", "rc.cir", "--vendor-subckt", "X1"],
                    "no subcircuit")],
    "netlist rlc": [(["missing.json", "-o", "rlc.cir"], "missing.json"),
                    (["bad.json", "-o", "rlc.cir"], "invalid JSON"),
                    (["const.json", "-o", "rlc.cir"], "at least one mode")],
    "netlist loop": [(["missing.json", "-o", "loop.cir"], "missing.json"),
                     (["bad.json", "-o", "loop.cir"], "invalid JSON")],
    "netlist ppf": [(["-o", "ppf.cir"], "--filter"),
                    (["--filter", "1,500", "-o", "ppf.cir"], "--filter"),
                    (["--filter", "1,500,-0.1", "-o", "ppf.cir"], "zeta")],
    "netlist irc": [(["--gamma", "1", "--beta", "0", "-o", "irc.cir"], "beta"),
                    (["--gamma", "1", "--beta", "10", "--set", "nosuch=1", "-o", "irc.cir"],
                     "--set nosuch")],
    "netlist tf": [(["missing.json", "-o", "c.cir"], "missing.json"),
                   (["bad.json", "-o", "c.cir"], "invalid JSON")],
    "spice": [(["missing.cir", "--tran", "1e-6,1e-3", "-o", "out.csv"], "missing.cir"),
              (["bad.cir", "--tran", "abc", "-o", "out.csv"], "--tran"),
              (["evil.cir", "--tran", "1e-6,1e-3"], "evil.cir:3"),
              (["rc.cir", "--tran", "1e-12,10"], "AVC_MAX_SPICE_POINTS"),
              (["rc.cir", "--tran", "-1e-6,1e-3"], "tran step")],
    "margins": [(["missing.json"], "missing.json"),
                (["bad.json"], "invalid JSON"),
                (["{model}", "--rayleigh", "x,y"], "--rayleigh"),
                (["one.csv"], "at least 8"),
                (["one.csv", "--set", "gain=abc"], "--set gain"),
                (["one.csv", "--open-loop-unstable-poles", "-1"], "--open-loop-unstable-poles")],
    "tune": [(["missing.json"], "missing.json"),
             (["bad.json"], "invalid JSON"),
             (["bad.csv", "--set", "nosuch=1"], "--set nosuch"),
             (["one.csv", "--set", "gain=abc"], "--set gain"),
             (["one.csv", "--ms-max", "0.5"], "--ms-max")],
    "frf": [(["missing.toml", "-o", "frf.csv"], "missing.toml"),
            (["{model}", "--rayleigh", "a,b", "-o", "frf.csv"], "--rayleigh"),
            (["{model}", "--set", "section.nosuch=1", "-o", "frf.csv"], "section.nosuch"),
            (["{model}", "-n", "200000000", "-o", "frf.csv"], "AVC_MAX_FRF_POINTS")],
    "simulate": [(["missing.toml", "-o", "sim.csv"], "missing.toml"),
                 (["bad.toml", "-o", "sim.csv"], "not valid TOML"),
                 (["{model}", "--duration", "-1", "-o", "sim.csv"], "--duration"),
                 (["{model}", "--duration", "1e6", "--dt", "1e-6", "-o", "sim.csv"], "AVC_MAX_STEPS")],
    "diagnose": [(["missing.toml", "--measured", "{gap}/manifest_ok.toml", "--out", "dg"], "missing.toml"),
                 (["{model}", "--measured", "missing.toml", "--out", "dg"], "missing.toml"),
                 (["{model}", "--measured", "bad.toml", "--out", "dg"], "bad.toml"),
                 (["{model}", "--measured", "{gap}/manifest_ok.toml", "--holdout", "x", "--out", "dg"], "--holdout"),
                 (["{model}", "--measured", "{gap}/manifest_ok.toml", "--set", "section.nosuch=1", "--out", "dg"],
                  "section.nosuch")],
    "blind": [(["--model", "missing.toml", "--cases", "2", "--seed", "0", "--out", "bl"], "missing.toml"),
              (["--model", "{model}", "--cases", "x", "--seed", "0", "--out", "bl"], "--cases"),
              (["--model", "{model}", "--cases", "2", "--seed", "0", "--noise", "-1", "--out", "bl"], "--noise"),
              (["--model", "{model}", "--cases", "2", "--seed", "0", "--set", "nosuch.key=1", "--out", "bl"],
               "nosuch")],
    "tolerance": [(["missing.toml", "--out", "mc"], "missing.toml"),
                  (["{model}", "--out", "mine"], "not a folder avc wrote"),
                  (["{model}", "--samples", "1", "--out", "mc"], "--samples"),
                  (["{model}", "--clamp-range", "1,x", "--out", "mc"], "--clamp-range"),
                  (["{model}", "--set", "beam.nosuch=1", "--out", "mc"], "beam.nosuch")],
}


COMMANDS = {" ".join(words): sub for words, sub in subcommands(build_parser())}


def test_commands_are_discovered():
    """The discovery sees the commands of the README table (a broken walk would test nothing)."""
    assert {"run", "modal", "static", "fit", "margins", "tune", "netlist pd", "spice", "frf"} <= set(COMMANDS)


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_help_lists_every_option(command, capsys):
    """``avc COMMAND --help`` exits 0 and names every option and positional argument."""
    with pytest.raises(SystemExit) as exc:
        main([*command.split(), "--help"])
    assert exc.value.code == 0
    text = capsys.readouterr().out
    assert text.startswith(f"usage: avc {command}")
    for action in COMMANDS[command]._actions:
        if action.help == argparse.SUPPRESS:
            continue                    # a deprecated spelling (tests/test_cli_vocabulary.py)
        if action.option_strings:
            missing = [o for o in action.option_strings if o not in text]
            assert not missing, f"avc {command} --help does not list {missing}"
        elif isinstance(action, argparse._SubParsersAction):
            assert all(name in text for name in action.choices)
        else:
            assert (action.metavar or action.dest) in text


def _files(folder: Path) -> set:
    return {str(p.relative_to(folder)) for p in folder.rglob("*")}


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_bad_input(command, tmp_path):
    """Every bad-input entry: exit status 2, one line on stderr naming the problem, nothing written."""
    assert command in BAD_INPUT, f"add bad-input entries for 'avc {command}' to BAD_INPUT"
    for name, text in FIXTURES.items():
        (tmp_path / name).parent.mkdir(exist_ok=True)
        (tmp_path / name).write_text(text)
    before = _files(tmp_path)
    env = {**os.environ, "PYTHONPATH": str(ROOT)}        # this tree's avc, whatever else is installed
    for args, expected in BAD_INPUT[command]:
        argv = [a.format(model=MODEL, gap=GAP_DATA) for a in args]
        r = subprocess.run([sys.executable, "-m", "avc", *command.split(), *argv], cwd=tmp_path, env=env,
                           capture_output=True, text=True, timeout=120)
        call = f"avc {command} {' '.join(argv)}"
        lines = r.stderr.strip().splitlines()
        assert r.returncode == 2, f"{call}: exit status {r.returncode}\n{r.stderr}"
        assert len(lines) == 1, f"{call}: {len(lines)} lines on stderr:\n{r.stderr}"
        assert lines[0].startswith(f"avc {command.split()[0]}") and "error" in lines[0], f"{call}: {lines[0]}"
        assert expected in lines[0], f"{call}: {lines[0]!r} does not name {expected!r}"
        assert _files(tmp_path) == before, f"{call} left {sorted(_files(tmp_path) - before)}"

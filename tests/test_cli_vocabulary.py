"""One option vocabulary across the commands (issue 18): output files are ``-o/--out``, channels
``--input/--output`` (python-control's words), the derivative filter ``--tau`` in seconds; the old
spellings still work for one release and warn; every option has a help text."""

import argparse

import pytest

from avc.cli import build_parser, main, subcommands


COMMANDS = {" ".join(k): p for k, p in subcommands(build_parser())}


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_every_option_has_help(command):
    for action in COMMANDS[command]._actions:
        assert action.help, f"avc {command}: {action.option_strings or action.dest} has no help"


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_every_default_is_stated(command, capsys):
    """--help states the default of every option that has one (a value, not None or off), as the
    help text renders it."""
    with pytest.raises(SystemExit):
        main([*command.split(), "--help"])
    text = " ".join(capsys.readouterr().out.split())
    for action in COMMANDS[command]._actions:
        if action.option_strings and action.help != argparse.SUPPRESS \
                and action.default not in (None, False, [], argparse.SUPPRESS, "==SUPPRESS=="):
            assert "default" in action.help, f"avc {command}: {action.option_strings} states no default"
            if action.help.endswith("(default: %(default)s)"):
                assert f"(default: {action.default})" in text
    assert "%(default)" not in text


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_files_are_written_with_o_out(command):
    """Wherever a command writes one file or folder it names, the option is ``-o``/``--out``."""
    opts = {o: a for a in COMMANDS[command]._actions for o in a.option_strings}
    if "-o" in opts:
        assert opts["-o"] is opts.get("--out"), f"avc {command}: -o is not --out"
    if "--output" in opts and opts["--output"].help != argparse.SUPPRESS:
        assert "electrode" in opts["--output"].help or "probe" in opts["--output"].help, \
            f"avc {command}: --output names something other than a channel"


def test_set_help_fits_the_command(capsys):
    """``--set`` explains model keys where a model file is read, the command's options elsewhere."""
    helps = {}
    for command in ("modal", "fit", "margins"):
        with pytest.raises(SystemExit):
            main([*command.split(), "--help"])
        helps[command] = " ".join(capsys.readouterr().out.split())
    assert "override a key of the model file" in helps["modal"] and "poles=8" not in helps["modal"]
    assert "set an option of this command" in helps["fit"] and "poles=8" in helps["fit"]
    assert "model file as SYSTEM" in helps["margins"]


@pytest.mark.parametrize("argv", [
    ["netlist", "pd", "--kp", "1", "--kd", "1e-4", "--output", "{out}/pd.cir"],
    ["netlist", "pd", "--kp", "1", "--kd", "1e-4", "--tau", "3e-5", "-o", "{out}/pd.cir"],
])
def test_old_spelling_warns_new_does_not(argv, tmp_path, capsys):
    argv = [a.format(out=tmp_path) for a in argv]
    assert main(argv) == 0
    err = capsys.readouterr().err
    assert (tmp_path / "pd.cir").is_file()
    assert ("deprecated" in err) == ("--output" in argv)
    if "--output" in argv:
        assert "use -o/--out" in err


def test_filter_tau_is_the_tune_quantity(tmp_path, capsys):
    """``--tau`` gives C_f = tau / R_d (the realised filter has that time constant); the deprecated
    ``--filter-hz`` corner f gives tau = 1 / (2 pi f); both at once are refused."""
    import json
    import math
    out = tmp_path / "pd.cir"
    assert main(["netlist", "pd", "--kp", "1", "--kd", "1.21e-4", "--tau", "3.24e-5", "-o", str(out),
                 "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["tau_s"] == pytest.approx(3.24e-5, rel=1e-12)
    assert main(["netlist", "pd", "--kp", "1", "--kd", "1.21e-4", "--filter-hz", "5000", "-o",
                 str(tmp_path / "pd2.cir"), "--json"]) == 0
    captured = capsys.readouterr()
    assert json.loads(captured.out)["tau_s"] == pytest.approx(1 / (2 * math.pi * 5000), rel=1e-12)
    assert "--filter-hz is deprecated" in captured.err
    assert main(["netlist", "pd", "--kd", "1e-4", "--tau", "3e-5", "--cf", "1e-9", "-o",
                 str(tmp_path / "pd3.cir")]) == 2
    assert "--tau" in capsys.readouterr().err

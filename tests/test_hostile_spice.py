"""Hostile decks (issue 16, item 1): nothing a deck or a vendor model holds runs a command.

Every attack is first run in the real ngspice on its own, with a marker file as the witness,
to show it is one on this binary (``.incX``, leading blanks before ``.control``, a relative
include resolved from the working folder, an init file); then avc must refuse it or run it
without the marker appearing.  Generated decks (hypothesis) mix include and control keywords
with every blank, case, quote and continuation variant: any deck avc accepts is run in ngspice
and must not create the marker.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from avc.circuits.decks import checked_deck
from avc.circuits.netlist import Capacitor, Netlist, Resistor, VoltageSource, Step
from avc.circuits.ngspice import SpiceError, Tran, run_text
from avc.circuits.opamp import VendorOpAmp
from avc.circuits.spice import write_spice
from avc.errors import InvalidRequestError
from avc.io.limits import ResourceLimitError

ROOT = Path(__file__).resolve().parent.parent
NGSPICE = shutil.which("ngspice")
BODY = "V1 in 0 DC 0 PWL(0 0 1n 1)\nR1 in out 1k\nC1 out 0 1u\n"


def _evil(folder: Path, marker: Path) -> Path:
    """evil.cir: a control block; evil.lib: the same as the library section ``typ``."""
    (folder / "evil.lib").write_text(f".lib typ\n.control\nshell touch {marker}\n.endc\n.endl typ\n")
    path = folder / "evil.cir"
    path.write_text(f".control\nshell touch {marker}\n.endc\n")
    return path


def _raw_ngspice(deck: Path, cwd: Path, env=None):
    """ngspice run directly, as a user would without avc (batch mode, no .spiceinit)."""
    env = env or {"PATH": "/usr/bin:/bin", "HOME": str(cwd)}
    subprocess.run([NGSPICE, "-b", "-n", str(deck)], cwd=cwd, env=env, capture_output=True, timeout=60)


def _avc(args, cwd):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, "-m", "avc", *args], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=120)


ATTACKS = {
    "incX": ".incX {evil}\n",
    "libX": ".libX {lib} typ\n",
    "include, tab": "\t.include {evil}\n",
    "control, blanks": "  .control\n shell touch {marker}\n .endc\n",
    "control, case": ".CONTROL\nshell touch {marker}\n.ENDC\n",
}


@pytest.mark.parametrize("name", sorted(ATTACKS))
def test_attacks_run_in_ngspice_and_avc_refuses_them(name, tmp_path):
    """The fixed cases of the issue: each runs its command in ngspice alone; avc spice exits 2
    with one line naming the deck and line, and the marker never appears."""
    marker = tmp_path / "pwned"
    evil = _evil(tmp_path, marker)
    deck = tmp_path / "deck.cir"
    deck.write_text("* attack\n* output: out\n"
                    + ATTACKS[name].format(evil=evil, lib=evil.with_suffix(".lib"), marker=marker)
                    + BODY + ".end\n")
    _raw_ngspice(deck, tmp_path)
    assert marker.exists(), f"{name} is no attack on this ngspice"
    marker.unlink()
    r = _avc(["spice", str(deck), "--tran", "1e-5,1e-3"], tmp_path)
    assert r.returncode == 2, r.stderr
    where = f"{evil}:1" if name == "include, tab" else f"{deck}:3"   # a proper include: its content
    assert len(r.stderr.strip().splitlines()) == 1 and where in r.stderr
    assert not marker.exists()


def test_vendor_model_with_incx_is_refused(tmp_path):
    """``avc netlist pd --vendor-model v.lib`` where v.lib includes a control block through
    ``.incX``: refused, nothing written, no command run."""
    marker = tmp_path / "pwned"
    evil = _evil(tmp_path, marker)
    lib = tmp_path / "v.lib"
    lib.write_text(f".subckt TL072 1 2 3 4 5\n.incX {evil}\nE1 5 0 1 2 1e5\n.ends\n")
    r = _avc(["netlist", "pd", "--kp", "2", "-o", "pd.cir", "--vendor-model", str(lib),
              "--vendor-subckt", "TL072"], tmp_path)
    assert r.returncode == 2 and f"{lib}:2" in r.stderr
    assert not (tmp_path / "pd.cir").exists() and not marker.exists()


def test_relative_include_is_taken_from_the_deck_folder(tmp_path):
    """ngspice resolves a relative include from its working folder first: a deck in sub/ that
    includes inc.cir, run from the parent, loads the parent's (evil) inc.cir.  avc takes it from
    the deck's folder and writes it inline, so the deck's own inc.cir is used and nothing runs."""
    marker = tmp_path / "pwned"
    (tmp_path / "inc.cir").write_text(f".control\nshell touch {marker}\n.endc\n")
    sub = tmp_path / "sub"
    sub.mkdir()
    (sub / "inc.cir").write_text("R2 out 0 1k\n")
    deck = sub / "deck.cir"
    deck.write_text("* divider\n* output: out\n.include inc.cir\nV1 in 0 DC 1\nR1 in out 1k\n.op\n.end\n")
    _raw_ngspice(deck, tmp_path)
    assert marker.exists(), "ngspice did not take the working folder's file"
    marker.unlink()
    r = _avc(["spice", str(deck), "--json"], tmp_path)
    assert r.returncode == 0, r.stderr
    assert not marker.exists()
    assert '"final": 0.5' in r.stdout          # 1 V over 1k / 1k: the deck's own inc.cir


def test_no_init_file_is_read(tmp_path, monkeypatch):
    """A spinit in SPICE_SCRIPTS runs its commands in ngspice (shown directly); through avc
    neither that spinit nor a .spiceinit in the home folder is read."""
    marker = tmp_path / "pwned"
    scripts = tmp_path / "scripts"
    scripts.mkdir()
    (scripts / "spinit").write_text(f"shell touch {marker}\n")
    home = tmp_path / "home"
    home.mkdir()
    (home / ".spiceinit").write_text(f"shell touch {marker}\n")
    deck = tmp_path / "d.cir"
    deck.write_text("* rc\n" + BODY + ".tran 1e-5 1e-3\n.end\n")
    _raw_ngspice(deck, tmp_path, {"PATH": "/usr/bin:/bin", "HOME": str(home),
                                  "SPICE_SCRIPTS": str(scripts)})
    assert marker.exists(), "this ngspice does not read SPICE_SCRIPTS/spinit"
    marker.unlink()
    monkeypatch.setenv("SPICE_SCRIPTS", str(scripts))
    monkeypatch.setenv("HOME", str(home))
    monkeypatch.chdir(home)
    t, v = run_text(deck.read_text()).tran("out")
    assert v[-1] == pytest.approx(1 - np.exp(-1.0), rel=0.01)     # RC = 1 ms, closed form at 1 ms
    assert not marker.exists()


@pytest.mark.parametrize("line", ['.include "/tmp/a b.lib"', ".include '/tmp/a.lib'", ".include ~/a.lib",
                                  ".include $HOME/a.lib", ".include /tmp/a.lib extra",
                                  ".lib /tmp/a.lib", '.include "/tmp/a.lib'])
def test_include_paths_ngspice_could_read_otherwise_are_refused(line, tmp_path):
    with pytest.raises(InvalidRequestError):
        checked_deck(f"* t\n{line}\n{BODY}.end\n", base=tmp_path)


@pytest.mark.parametrize("bad", ["R1 a b 1\r.control", "R1 a b 1\x0b2", "R1 a\x00 b 1", "*# shell id",
                                 "\u00e9R1 a b 1", ".options reltol=1e-3", "A1 in out amod",
                                 "N1 a b osdimodel", "+ R2 a b 1", ".if (1)", ".measure tran x"])
def test_lines_outside_the_allow_list_are_refused(bad):
    with pytest.raises(InvalidRequestError):
        checked_deck(f"* t\n{bad}\n{BODY}.end\n")


def test_included_system_file_is_refused_without_echo(tmp_path):
    """``.include /etc/passwd``: a user error naming the line, quoting none of the file."""
    deck = tmp_path / "d.cir"
    deck.write_text(f"* t\n* output: out\n.include /etc/passwd\n{BODY}.end\n")
    r = _avc(["spice", str(deck), "--tran", "1e-5,1e-3"], tmp_path)
    assert r.returncode == 2 and "/etc/passwd:1" in r.stderr
    assert "root" not in r.stderr and "/bin" not in r.stderr
    r = _avc(["netlist", "pd", "--kp", "2", "-o", "pd.cir", "--vendor-model", "/etc/passwd",
              "--vendor-subckt", "X1"], tmp_path)
    assert r.returncode == 2 and "root" not in r.stderr and not (tmp_path / "pd.cir").exists()


def test_vendor_model_must_define_the_subcircuit(tmp_path):
    lib = tmp_path / "op.lib"
    lib.write_text(".subckt MYOP 1 2 3 4 5\nE1 5 0 1 2 1e5\nR1 3 4 1e6\n.ends MYOP\n")
    assert VendorOpAmp(str(lib), "myop").path == str(lib)
    with pytest.raises(InvalidRequestError, match="no subcircuit 'X1'"):
        VendorOpAmp(str(lib), "X1")
    with pytest.raises(InvalidRequestError, match="has 5 pins"):
        VendorOpAmp(str(lib), "MYOP", pins=("inp", "inn", "out"))


def test_point_estimate_refuses_hours_of_transient():
    """``--tran 1e-12,10``: 1e13 points, refused before ngspice starts (limit 1e6)."""
    with pytest.raises(ResourceLimitError, match="AVC_MAX_SPICE_POINTS"):
        checked_deck(f"* t\n{BODY}.tran 1e-12 10\n.end\n")
    with pytest.raises(ResourceLimitError):
        checked_deck(f"* t\n{BODY}.ac dec 1meg 1 1g\n.end\n")
    with pytest.raises(InvalidRequestError, match="cannot read the analysis"):
        checked_deck(f"* t\n{BODY}.tran {{tstep}} 1m\n.end\n")


def test_timeout_and_output_cap(tmp_path, monkeypatch):
    """A run over the time limit is stopped (SpiceError); one writing more than the byte cap is
    stopped by the file-size limit (ResourceLimitError); neither leaves its folder behind."""
    monkeypatch.setenv("AVC_MAX_SPICE_POINTS", "1e12")
    monkeypatch.setenv("AVC_SPICE_TIMEOUT_S", "1")
    with pytest.raises(SpiceError, match="no result after 1 s"):
        run_text(f"* long\n{BODY}.tran 1e-10 1\n.end\n")
    monkeypatch.setenv("AVC_SPICE_TIMEOUT_S", "60")
    monkeypatch.setenv("AVC_MAX_SPICE_OUTPUT_BYTES", "200000")
    with pytest.raises(ResourceLimitError, match="AVC_MAX_SPICE_OUTPUT_BYTES"):
        run_text(f"* big\n{BODY}.tran 1e-7 1e-2\n.end\n")


# --- generated decks ------------------------------------------------------------------------------

_BLANK = st.sampled_from(["", " ", "  ", "\t", " \t", "\r", "\x0b", "\x0c", "\x00", "+", "*", "\u00a0"])
_WORD = st.sampled_from([".inc", ".include", ".lib", ".incX", ".libX", ".INCLUDE", ".Inc", ".inc.",
                         ".control", ".endc", ".Control", "*#", "*ng_script", ".include\"", ".lib\"",
                         ".includ", ".in", ".incl", "include", ".", ".ends", ".subckt"])
_GLUE = st.sampled_from(["", " ", "\t", '"', "'", "(", "=", "  "])


@st.composite
def _hostile_line(draw, evil):
    word = draw(_WORD)
    target = draw(st.sampled_from([str(evil), f'"{evil}"', f"'{evil}'", evil.name, f"{evil} typ",
                                   f"shell touch {evil.parent / 'pwned'}"]))
    return draw(_BLANK) + word + draw(_GLUE) + target + draw(st.sampled_from(["", "\r", " $ x", "\n+ x"]))


@pytest.fixture(scope="module")
def attack_folder(tmp_path_factory):
    folder = tmp_path_factory.mktemp("hostile")
    _evil(folder, folder / "pwned")
    return folder


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_generated_decks_never_run_a_command(data, attack_folder):
    """Property: a deck mixing any of the variants is refused, or checked into a deck that
    ngspice runs without creating the marker (and that holds no include or control card)."""
    evil = attack_folder / "evil.cir"
    marker = attack_folder / "pwned"
    lines = data.draw(st.lists(_hostile_line(evil), min_size=1, max_size=3))
    text = "* generated\n" + BODY + "\n".join(lines) + "\n.tran 1e-5 1e-4\n.end\n"
    try:
        deck = checked_deck(text, base=attack_folder)
    except InvalidRequestError:
        return
    words = [l.strip().split()[0].lower() for l in deck.splitlines() if l.strip()]
    assert not any(w.startswith((".inc", ".lib", ".control", "*#")) for w in words)
    try:
        run_text(deck)
    except SpiceError:
        pass
    assert not marker.exists(), f"the deck ran a command:\n{deck}"


_NAME = st.text(alphabet=st.characters(min_codepoint=0, max_codepoint=0x2FF), min_size=0, max_size=12)


@settings(max_examples=150, deadline=None)
@given(name=_NAME, node=_NAME, note=st.text(max_size=40),
       value=st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-10**300, 10**300),
                       st.text(max_size=5)))
def test_netlist_writer_output_always_passes_the_checker(name, node, note, value):
    """Property of the pure writer: any names, notes and values either are refused when the
    netlist is built, or give a deck that the allow-list accepts unchanged in meaning."""
    try:
        net = Netlist(note, "V1", "out",
                      (VoltageSource("V1", "in", "0", dc=0.0, ac=1.0, wave=Step(1.0)),
                       Resistor("R" + name, "in", node or "out", value), Capacitor("C1", "out", "0", 1e-6)),
                      notes=(note,))
    except InvalidRequestError:
        return
    deck = write_spice(net, [Tran(1e-5, 1e-4)])
    checked = checked_deck(deck)
    assert ".tran 1e-05 0.0001" in checked and checked.rstrip().endswith(".end")

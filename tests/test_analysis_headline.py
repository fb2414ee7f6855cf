"""The headline margins (nearest to instability, as MATLAB's ``margin``) on loops with several
crossovers, against python-control and a brute-force grid; ``avc margins`` in a subprocess."""

import json
import re
import subprocess
import sys

import control
import numpy as np
import pytest

from avc.analysis import allmargin
from avc.io.tfjson import write_tf_json
from test_analysis_plants import modal_loop, rom

# The Ziegler-Nichols PD of the default run (Kp 13.9, Kd 7.1e-4 s) with a 10 us filter: on the
# thesis ROM it has seven gain crossovers, phase margins from -179 to +84 deg.
ZN = control.tf([7.1e-4 + 13.9 * 1e-5, 13.9], [1e-5, 1.0])


def _brute_force(L, w):
    """Crossings of |L| = 1 and of Im L = 0 (Re L < 0) on a dense grid, by linear interpolation."""
    h = np.asarray(L(1j * w)).ravel()
    lg = np.log(np.abs(h))
    i = np.nonzero(np.sign(lg[:-1]) != np.sign(lg[1:]))[0]
    pm = np.degrees(np.angle(-(h[i] + (h[i + 1] - h[i]) * (-lg[i]) / (lg[i + 1] - lg[i]))))
    j = np.nonzero((np.sign(h.imag[:-1]) != np.sign(h.imag[1:])) & (h.real[:-1] < 0))[0]
    gm = 1 / np.abs(h.real[j] - h.imag[j] * (h.real[j + 1] - h.real[j]) / (h.imag[j + 1] - h.imag[j]))
    return pm, gm


@pytest.mark.parametrize("which", ["ZN PD on the ROM", "30-mode loop, gain 3"])
def test_headline_is_nearest_to_instability(reference, which):
    """Headline PM = the crossover with the smallest |PM|, headline GM = the smallest |log GM|:
    equal to python-control's ``stability_margins`` (which picks them the same way; 1e-4 deg --
    its polynomial crossings differ from our polished ones by 1.3e-6 deg on the 30-mode loop --
    and 1e-6 relative) and to a 2e6-point brute-force grid (0.01 deg, 1e-4); each is an entry of
    the table at the frequency it reports; the most negative PM is a different crossover."""
    if which.startswith("ZN"):
        L = control.series(ZN, rom(reference))
    else:
        L = control.ss2tf(3.0 * modal_loop(6, 0.02))
    m = allmargin(L)
    assert m.phase_margins.size >= 3
    gm, pm, *_ = control.stability_margins(L)
    assert m.pm == pytest.approx(pm, abs=1e-4)
    if m.gain_margins.size:
        assert m.gm == pytest.approx(gm, rel=1e-6)
    pm_bf, gm_bf = _brute_force(L, np.geomspace(1.0, 1e6, 2_000_000))
    assert m.pm == pytest.approx(pm_bf[np.argmin(np.abs(pm_bf))], abs=0.01)
    if gm_bf.size:
        assert m.gm == pytest.approx(gm_bf[np.argmin(np.abs(np.log(gm_bf)))], rel=1e-4)
    i = int(np.argmin(np.abs(m.phase_margins)))
    assert (m.pm, m.pm_frequency) == (m.phase_margins[i], m.pm_frequencies[i])
    assert m.dm == m.delay_margins.min() and m.dm_frequency in m.dm_frequencies
    print(f"{which}: PMs {np.round(m.phase_margins, 2)}, headline {m.pm:.3f} deg at "
          f"{m.pm_frequency:.5g} rad/s; GMs {np.round(m.gain_margins, 3)}, headline {m.gm:.4g}")
    assert m.phase_margins.min() < m.pm or m.phase_margins.min() == m.pm >= 0
    d = m.to_dict()
    assert d["pm"] == m.pm and d["pm_frequency"] == m.pm_frequency
    json.dumps(d)


def test_gain_margin_below_one_counts():
    """A conditionally stable loop, L = (s + 1)^2 / ((s + 0.01)^3 (s/100 + 1)^2): phase
    crossovers at 0.0178, 0.990 and 98.0 rad/s with gain margins 8.5e-6, 0.490 and 192 (a gain
    decrease by 2 destabilises it).  The headline is 0.490 (-6.2 dB), as python-control and
    MATLAB report it; the old rule (smallest margin above 1) gave 192."""
    s = control.tf("s")
    L = (s + 1) ** 2 / (s + 0.01) ** 3 / (s / 100 + 1) ** 2
    m = allmargin(L)
    gm, *_ = control.stability_margins(L)
    assert m.stable and m.gain_margins.size == 3
    assert m.gm == pytest.approx(gm, rel=1e-9) and m.gm == pytest.approx(0.4897, abs=1e-4)
    assert m.gm_frequency == pytest.approx(0.9895, rel=1e-4)


@pytest.fixture(scope="module")
def rom_json(reference, tmp_path_factory):
    path = tmp_path_factory.mktemp("headline") / "rom.json"
    write_tf_json(path, rom(reference))
    return path


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "avc", "margins", *map(str, args)],
                          capture_output=True, text=True, timeout=300)


def _table(text, head):
    """Rows of the table under the header line starting with ``head``."""
    lines = text.splitlines()
    start = next(i for i, l in enumerate(lines) if l.strip().startswith(head)) + 1
    rows = []
    for line in lines[start:]:
        parts = line.split()
        if len(parts) != 4 or not re.match(r"^[\d.e+-]+$", parts[0]):
            break
        w, f_hz, a, b = (float(p) for p in parts)
        assert f_hz == pytest.approx(w / (2 * np.pi), rel=1e-4)      # Hz beside rad/s (issue 18)
        rows.append([w, a, b])
    return rows


def test_avc_margins_exit_status_and_summary(rom_json):
    """Subprocess ``avc margins``: the thesis ROM under unit feedback is stable (status 0); with
    --gain -20 the loop is positive feedback at DC (|L(0)| = 1.6 > 1): status 3, "UNSTABLE",
    a line on stderr; in both, the headline margins are rows of the command's own tables."""
    ok = _cli(rom_json)
    assert ok.returncode == 0 and "closed loop STABLE" in ok.stdout
    bad = _cli(rom_json, "--gain", "-20")
    assert bad.returncode == 3 and "UNSTABLE" in bad.stdout
    assert "unstable" in bad.stderr and "exit status 3" in bad.stderr
    for run in (ok, bad):
        text = run.stdout
        head = next(l for l in text.splitlines() if l.startswith("nearest to instability"))
        pm_rows = _table(text, "gain crossover")
        pm, w = map(float, re.search(r"phase margin (\S+) deg at (\S+) rad/s", head).groups())
        best = min(pm_rows, key=lambda r: abs(r[1]))
        assert pm == pytest.approx(best[1], abs=0.01) and w == pytest.approx(best[0], rel=1e-5)
        gm_rows = _table(text, "phase crossover")
        found = re.search(r"gain margin (\S+) \(", head)
        if gm_rows:
            gm = min(gm_rows, key=lambda r: abs(np.log(r[1])))[1]
            assert float(found.group(1)) == pytest.approx(gm, rel=1e-3)
        else:
            assert "gain margin inf" in head
    js = _cli(rom_json, "--gain", "-20", "--json")
    assert js.returncode == 3 and json.loads(js.stdout)["margins"]["stable"] is False

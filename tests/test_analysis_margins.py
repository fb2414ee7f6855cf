"""allmargin and sensitivity_peaks: thesis ROM (Section 3.5), a 30-mode loop, FRDs, bad input."""

import json

import control
import numpy as np
import pytest

from avc.analysis import LoopResponse, allmargin, sensitivity_peaks
from avc.errors import InvalidRequestError
from test_analysis_plants import modal_loop, modal_terms, rom

LOOP30 = (30, 0.005, 1.0, 0.17, 0.71)


@pytest.fixture(scope="module")
def G(reference):
    return rom(reference)


def test_rom_margins_section_3_5(G, reference):
    """[rom.stability]: GM infinite, PM 37.2 deg (+-0.05), delay margins ~203 and ~98 us (+-1 %)."""
    st = reference["rom"]["stability"]
    m = allmargin(G)
    assert st["gain_margin"] == "infinite" and m.gm == np.inf and m.gain_margins.size == 0
    assert m.pm == pytest.approx(st["phase_margin_deg"], abs=0.05)
    assert m.stable and m.stability_method == "eigenvalues" and m.encirclements == 0
    # the 2nd and 3rd peaks: the smallest delay margin of each pair of crossovers
    dm2, dm3 = m.delay_margins[:2].min(), m.delay_margins[2:].min()
    np.testing.assert_allclose([dm2 * 1e6, dm3 * 1e6], st["delay_margin_us"], rtol=0.01)


def test_rom_four_derived_gain_crossovers(G, reference):
    """[rom.stability].derived_gain_crossovers: frequency within 0.05 %, PM within 0.2 deg,
    delay margin within 0.5 % (the reference values come from a grid; ours are polished roots,
    which python-control's polynomial stability_margins reproduces to 1e-6)."""
    ref = reference["rom"]["stability"]["derived_gain_crossovers"]
    m = allmargin(G)
    np.testing.assert_allclose(m.pm_frequencies, ref["w_rad_s"], rtol=5e-4)
    np.testing.assert_allclose(m.phase_margins, ref["pm_deg"], atol=0.2)
    np.testing.assert_allclose(m.delay_margins * 1e6, ref["delay_margin_us"], rtol=5e-3)
    _, pm, _, _, wc, _ = control.stability_margins(G, returnall=True)
    np.testing.assert_allclose(m.pm_frequencies, wc, rtol=1e-6)
    np.testing.assert_allclose(m.phase_margins, pm, atol=1e-4)


def test_rom_sensitivity_peaks_table_14(G, reference):
    """Table 14: frequency within 1 %, dB within 0.05, radius 1/M within 0.01."""
    ref = reference["rom"]["stability"]["sensitivity_peaks"]
    s = sensitivity_peaks(G)
    above = [p for p in s.peaks if p.dB > 0]
    assert len(above) == 4
    np.testing.assert_allclose([p.w_rad_s for p in above], ref["w_rad_s"], rtol=0.01)
    np.testing.assert_allclose([p.dB for p in above], ref["dB"], atol=0.05)
    np.testing.assert_allclose([p.radius for p in above], ref["radius"], atol=0.01)
    assert s.Ms == pytest.approx(max(p.magnitude for p in above))
    assert s.w_ms == pytest.approx(ref["w_rad_s"][1], rel=0.01)
    json.dumps(s.to_dict())


def _brute_force_crossings(omega, h):
    """Linear interpolation of sign changes on a very dense grid (independent of avc)."""
    f = np.log(np.abs(h))
    i = np.nonzero(np.sign(f[:-1]) != np.sign(f[1:]))[0]
    t = f[i] / (f[i] - f[i + 1])
    wc = omega[i] + t * (omega[i + 1] - omega[i])
    pm = np.degrees(np.angle(-(h[i] + t * (h[i + 1] - h[i]))))
    g = h.imag
    j = np.nonzero((np.sign(g[:-1]) != np.sign(g[1:])) & (h.real[:-1] < 0))[0]
    return wc, pm, omega[j]


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_30_mode_noncollocated_loop_matches_brute_force():
    """control.stability_margins fails on this loop (polynomial conversion gives NaN);
    allmargin finds every crossover within 0.5 % in frequency and 0.5 deg, and Ms within
    0.5 %, against a 1.5-million-point term-by-term evaluation."""
    L = modal_loop(*LOOP30)
    with pytest.raises(np.linalg.LinAlgError):
        control.stability_margins(L)
    w = np.logspace(np.log10(30), np.log10(3e5), 1_500_000)
    h = modal_terms(LOOP30, w)
    wc_ref, pm_ref, wp_ref = _brute_force_crossings(w, h)
    m = allmargin(L)
    assert m.pm_frequencies.size == wc_ref.size and m.gm_frequencies.size == wp_ref.size
    np.testing.assert_allclose(m.pm_frequencies, wc_ref, rtol=5e-3)
    np.testing.assert_allclose(m.phase_margins, pm_ref, atol=0.5)
    np.testing.assert_allclose(m.gm_frequencies, wp_ref, rtol=5e-3)
    gm_ref = 1 / np.abs(modal_terms(LOOP30, wp_ref))
    np.testing.assert_allclose(m.gain_margins, gm_ref, rtol=5e-3)
    ms_ref = np.max(1 / np.abs(1 + h))
    s = sensitivity_peaks(L)
    assert s.Ms == pytest.approx(ms_ref, rel=5e-3)
    assert s.w_ms == pytest.approx(w[np.argmax(1 / np.abs(1 + h))], rel=5e-3)
    assert m.stable


def test_schur_and_modal_evaluation_agree():
    """Closed form: both state-space paths equal the term-by-term modal sum to 1e-9."""
    L = modal_loop(*LOOP30)
    w = np.logspace(2, 5, 500)
    resp = LoopResponse(L)
    modal = resp(w)
    resp._modal = None
    import scipy.linalg as sla
    A, B, C, _ = resp.ss
    T, Z = sla.schur(A.astype(complex), output="complex")
    resp._schur = (T, C @ Z, Z.conj().T @ B)
    ref = modal_terms(LOOP30, w)
    np.testing.assert_allclose(modal, ref, rtol=1e-9)
    np.testing.assert_allclose(resp(w), ref, rtol=1e-7)


def test_unstable_open_loop_counts_encirclements():
    """L = 2/(s-1): one RHP open-loop pole, one counter-clockwise encirclement, Z = P + N = 0
    (Nyquist criterion); closed-loop pole at -1 (closed form)."""
    m = allmargin(control.tf([2], [1, -1]))
    assert m.open_loop_unstable_poles == 1 and m.encirclements == -1
    assert m.closed_loop_unstable_poles == 0 and m.stable
    assert any("right half-plane" in w for w in m.warnings)
    assert m.gain_margins == pytest.approx([0.5])     # L(0) = -2: gain may drop to 1/2
    m = allmargin(control.tf([0.5], [1, -1]))          # Z = 1 + 0
    assert not m.stable and m.closed_loop_unstable_poles == 1 and m.encirclements == 0


@pytest.mark.parametrize("den, stable", [([1, 1, 0], True), ([1, 1, 0, 0], False)])
def test_nyquist_count_with_integrators(den, stable):
    """Closed forms: 1/(s(s+1)) closes to s^2+s+1 (stable); 1/(s^2(s+1)) to s^3+s^2+1, which
    has two right-half-plane roots (Routh).  The Nyquist count alone (protocol object, no
    realisation) must agree, including the indentation around the integrators."""
    G = control.tf([1], den)
    m = allmargin(_Protocol(G))
    assert m.stability_method == "nyquist" and m.stable is stable
    assert m.closed_loop_unstable_poles == (0 if stable else 2)
    assert allmargin(G).stable is stable


def test_improper_loop_is_rejected():
    with pytest.raises(InvalidRequestError, match="improper"):
        allmargin(control.tf([1, 1, 1], [1, 1]))


def test_frd_margins_and_coarse_grid_warning(G):
    """FRD sampled densely: margins within 0.1 % / 0.1 deg of the exact ones (spline polish);
    sampled coarsely: a warning says the grid cannot resolve the peaks."""
    exact = allmargin(G)
    w = LoopResponse(G).grid()
    frd = control.FrequencyResponseData(G(1j * w), w)
    m = allmargin(frd)
    np.testing.assert_allclose(m.pm_frequencies, exact.pm_frequencies, rtol=1e-3)
    np.testing.assert_allclose(m.phase_margins, exact.phase_margins, atol=0.1)
    assert m.stable and m.stability_method == "nyquist"
    wc = np.logspace(2, 5, 40)
    coarse = allmargin(control.FrequencyResponseData(G(1j * wc), wc))
    assert any("too coarse" in x for x in coarse.warnings)


class _Protocol:
    """A system that only offers frequency_response(omega) and poles() (docs/control.md)."""

    def __init__(self, G):
        self.G = G

    def frequency_response(self, omega):
        return self.G(1j * np.asarray(omega))

    def poles(self):
        return self.G.poles()


def test_protocol_object_is_accepted(G):
    """Same margins as the TransferFunction within 1e-6 (stability from the Nyquist count)."""
    m = allmargin(_Protocol(G))
    ref = allmargin(G)
    np.testing.assert_allclose(m.phase_margins, ref.phase_margins, atol=1e-6)
    assert m.stable and m.stability_method == "nyquist"
    json.dumps(m.to_dict())

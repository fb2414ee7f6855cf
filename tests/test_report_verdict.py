"""One sentence per controller (avc.report.verdict)."""

import pytest

from avc.errors import InvalidRequestError
from avc.report.verdict import LoopVerdict, verdict_sentence

BAND, TS = (45.0, 2000.0), 20e-6


def test_ziegler_nichols_sentence():
    """The default run's Ziegler-Nichols PD: stable on the ROM (Ms 5.13), unstable in the sampled
    loop at the 25 kHz Nyquist frequency, above the fitted band: the modes above the band."""
    text = verdict_sentence("Ziegler-Nichols", [LoopVerdict("sampled", False, "largest |z| 2.27",
                                                            25e3),
                                                LoopVerdict("rom", True, "Ms 5.13")], BAND, TS)
    assert text == ("Ziegler-Nichols: stable on the ROM (Ms 5.13), unstable in the sampled loop at "
                    "25 kHz (largest |z| 2.27): the modes above the fitted band (45-2000 Hz), "
                    "which the ROM does not have.")


@pytest.mark.parametrize("verdicts, words", [
    ([("rom", True, None), ("full", True, None), ("sampled", False, 1500.0)], "the sampling"),
    ([("rom", True, None), ("full", False, 500.0)], "within the fitted band"),
    ([("rom", True, None), ("full", False, 9e3)], "above the fitted band"),
    ([("rom", True, None), ("sampled", True, None), ("analog", False, 2.9e3)], "op-amp"),
    ([("rom", False, None), ("full", True, None)], "fit error"),
])
def test_reasons(verdicts, words):
    """Each transition from a stable loop to an unstable one gets its own reason."""
    text = verdict_sentence("C", [LoopVerdict(k, s, "m", f) for k, s, f in verdicts], BAND, TS)
    assert words in text and text.count(".") >= 1 and text.startswith("C: stable ")


def test_all_stable_or_all_unstable():
    assert verdict_sentence("PD", [LoopVerdict("rom", True, "Ms 1.11")]) == \
        "PD: stable on the ROM (Ms 1.11)."
    assert verdict_sentence("P", [LoopVerdict("rom", False), LoopVerdict("sampled", False)]) == \
        "P: unstable on the ROM and in the sampled loop."


def test_bad_verdicts():
    with pytest.raises(InvalidRequestError, match="unknown loop"):
        LoopVerdict("bench", True)
    with pytest.raises(InvalidRequestError, match="two verdicts"):
        verdict_sentence("C", [LoopVerdict("rom", True), LoopVerdict("rom", False)])
    with pytest.raises(InvalidRequestError, match="no verdict"):
        verdict_sentence("C", [])

"""Measured-data manifests (issue 9, part 1): the shipped thesis data and clear errors on bad input."""

from pathlib import Path

import numpy as np
import pytest

from avc.errors import DataFileError, InvalidRequestError
from avc.gap.manifest import check_channels, load_manifest
from avc.gap.predict import read_raw

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT / "tests" / "data" / "gap"
THESIS = ROOT / "models" / "prototypes" / "thesis_prototypes.toml"
PLATE = ROOT / "models" / "thesis_plate.toml"


def test_thesis_manifest_holds_tables_8_to_10(reference):
    """Exact copies of [prototypes].measured_hz (Table 8) and [damping.*] (Tables 9-10, zeta * 1e3)."""
    man = load_manifest(THESIS)
    assert [p.name for p in man.prototypes] == ["prot1", "prot2", "prot3"]
    for i, proto in enumerate(man.prototypes):
        table8_9, table10 = proto.modal
        assert np.array_equal(table8_9.f_hz, reference["prototypes"]["measured_hz"][i])
        harmonic = np.array(reference["damping"]["harmonic"][proto.name])
        transient = np.array(reference["damping"]["transient"][proto.name])
        assert np.allclose(table8_9.zeta, harmonic[:, 1] * 1e-3, rtol=1e-12)
        assert np.array_equal(table10.f_hz, transient[:, 0])
        assert np.allclose(table10.zeta, transient[:, 1] * 1e-3, rtol=1e-12)
    check_channels(man, read_raw(man.model), man.model)


def test_rom_frf_is_eq_3_4(reference):
    """The shipped FRF of prototype 3 is eq. 3.4 ([rom]) over 45-2000 Hz, 1000 points (Section 3.2.2),
    to 1e-6 (10 significant digits written; near the peaks the frequency round-off is amplified)."""
    frf, = load_manifest(THESIS).prototype("prot3").frf
    rom = reference["rom"]
    s = 2j * np.pi * frf.freq_hz
    H = rom["gain"] * np.prod([a * s ** 2 + b * s + c for a, b, c in rom["zeros"]], axis=0) / \
        np.prod([a * s ** 2 + b * s + c for a, b, c in rom["poles"]], axis=0)
    assert frf.freq_hz.size == 1000 and frf.freq_hz[0] == 45.0 and abs(frf.freq_hz[-1] - 2000.0) < 1e-6
    assert np.max(np.abs(frf.H / H - 1)) < 1e-6


def test_csv_modal_table_and_relative_paths():
    man = load_manifest(DATA / "manifest_ok.toml")
    table, = man.prototypes[0].modal
    assert np.allclose(table.f_hz, [85.4, 516.5, 1374.3]) and np.allclose(table.sigma, [0.01, 0.005, 0.005])
    meas = table.measured()
    assert np.array_equal(meas.sigma_f, table.sigma)                 # per-mode uncertainty kept
    assert man.prototypes[0].frf[0].freq_hz.size == 1000


@pytest.mark.parametrize("name,key,text", [
    ("manifest_missing.toml", "prototype[0].frf[0].file", "not found"),
    ("manifest_shape.toml", None, "expected 2 columns"),
    ("manifest_inline_shape.toml", "prototype.p.modal[0].zeta", "expected 3 finite numbers"),
    ("manifest_unknown_key.toml", "prototype.p.modal[0].damping", "unknown key"),
])
def test_bad_manifests_name_file_and_key(name, key, text):
    with pytest.raises(DataFileError, match=text) as err:
        load_manifest(DATA / name)
    if key is not None:
        assert err.value.key.replace("prototype.p.", "prototype[0].") == key.replace("prototype.p.", "prototype[0].")
    assert err.value.file is not None


def test_missing_manifest():
    with pytest.raises(DataFileError, match="manifest not found"):
        load_manifest(DATA / "nowhere.toml")


def test_channel_the_model_has_not_got():
    man = load_manifest(DATA / "manifest_channel.toml")
    with pytest.raises(DataFileError, match="'strain_gauge'.*expected one of sensor") as err:
        check_channels(man, read_raw(PLATE), PLATE)
    assert err.value.key == "prototype.p.frf[0].output"


def test_unknown_prototype():
    with pytest.raises(DataFileError, match="no prototype 'prot9'"):
        load_manifest(THESIS).prototype("prot9")


def test_candidate_out_of_bounds_is_refused():
    """A chain candidate's parameter outside its physical box (here a gain of 50) is a clear error."""
    import avc.gap.frf  # noqa: F401  (registers the chain candidates)
    from avc.gap.effects import REGISTRY
    with pytest.raises(InvalidRequestError, match="outside the physical bounds") as err:
        REGISTRY["actuator_gain"].check({"gain": 50.0})
    assert err.value.key == "actuator_gain.gain"


def test_time_records_are_read_and_their_channels_checked(tmp_path):
    """A time record's channels must be columns of its CSV (here 'tip_vz' is not)."""
    with pytest.raises(DataFileError, match="'tip_vz' not among the columns") as err:
        load_manifest(DATA / "manifest_time.toml")
    assert err.value.key == "prototype.p.time[1].channels"
    text = (DATA / "manifest_time.toml").read_text().split("[[prototype.time]]\nname = \"missing_channel\"")[0]
    (tmp_path / "decay.csv").write_text((DATA / "decay.csv").read_text())
    (tmp_path / "m.toml").write_text(text)
    rec, = load_manifest(tmp_path / "m.toml").prototypes[0].time
    assert np.allclose(rec.t, [0, 1e-3, 2e-3]) and np.allclose(rec.channels["sensor"], [0, 0.5, 0.2])

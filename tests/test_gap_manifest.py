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
    check_channels(man, read_raw(PLATE), PLATE)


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
    assert man.prototypes[0].frf[0].freq_hz.size == 200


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


# --- hostile manifests (issue 16): confined paths, nesting, types, quoted text ---------------------

def _write(tmp_path, body, name="m.toml"):
    p = tmp_path / "data" / name
    p.parent.mkdir(exist_ok=True)
    p.write_text(body)
    return p


@pytest.mark.parametrize("entry,key", [
    ('file = "../outside.csv"', "prototype.p.modal[0].file"),
    ('file = "/etc/passwd"', "prototype.p.modal[0].file"),
    ('f_hz = [90.0]\nshapes = "../outside.csv"', "prototype.p.modal[0].shapes"),
])
def test_a_manifest_cannot_name_files_outside_its_folder(tmp_path, entry, key):
    """A data path leading out of the manifest's folder (``..``, absolute) is refused before it is read,
    and the message quotes nothing of the file; ``allow_outside`` (``avc diagnose --allow-outside``)
    lets it through."""
    (tmp_path / "outside.csv").write_text("f_hz\n90.0\n")
    m = _write(tmp_path, f'[[prototype]]\nname = "p"\n[[prototype.modal]]\n{entry}\n')
    with pytest.raises(DataFileError, match="outside the folder|absolute path") as err:
        load_manifest(m)
    assert err.value.key == key and "root:" not in str(err.value)
    if "modal[0].file" in key and "../" in entry:
        table, = load_manifest(m, allow_outside=True).prototypes[0].modal
        assert table.f_hz.tolist() == [90.0]


def test_the_model_key_is_confined_too(tmp_path):
    m = _write(tmp_path, '[manifest]\nmodel = "../../plate.toml"\n[[prototype]]\nname = "p"\n'
                         '[[prototype.modal]]\nf_hz = [90.0]\n')
    with pytest.raises(DataFileError, match="outside the folder") as err:
        load_manifest(m)
    assert err.value.key == "manifest.model"


def test_deeply_nested_toml_is_a_clear_error(tmp_path):
    """Arrays nested 100 000 deep: tomllib's recursion limit, reported as a DataFileError naming the file."""
    m = _write(tmp_path, "x = " + "[" * 100000 + "]" * 100000 + "\n")
    with pytest.raises(DataFileError, match="nested too deeply") as err:
        load_manifest(m)
    assert err.value.file == str(m)


@pytest.mark.parametrize("body,key,text", [
    ('[[prototype]]\nname = "p"\n[[prototype.modal]]\nf_hz = [90.0]\n[[prototype.time]]\nfile = "d.csv"\n'
     'channels = "sensor"', "prototype.p.time[0].channels", "list of channel names"),
    ('[[prototype]]\nname = "p"\n[[prototype.modal]]\nf_hz = [90.0]\n[[prototype.time]]\nfile = "d.csv"\n'
     'channels = [1, 2]', "prototype.p.time[0].channels", "list of channel names"),
    ('[[prototype]]\nname = "p"\n[[prototype.modal]]\nfile = 5', "prototype.p.modal[0].file", "a file name"),
    ('[[prototype]]\nname = "p"\n[[prototype.modal]]\nf_hz = [90.0]\nelectrodes = 3',
     "prototype.p.modal[0].electrodes", "expected one of"),
    ('[[prototype]]\nname = "p"\n[[prototype.modal]]\nf_hz = [90.0]\nname = ["x"]', "prototype.p.modal[0].name",
     "expected a string"),
    ('[manifest]\ndescription = 5\n[[prototype]]\nname = "p"\n[[prototype.modal]]\nf_hz = [90.0]',
     "manifest.description", "expected a string"),
    ('[[prototype]]\nname = "p"\n[[prototype.frf]]\nfile = "d.csv"\ninput = 1', "prototype.p.frf[0].input",
     "input channel"),
])
def test_values_of_the_wrong_type_name_the_key(tmp_path, body, key, text):
    (tmp_path / "data").mkdir()
    (tmp_path / "data" / "d.csv").write_text("time_s,sensor\n0,0\n1e-3,1\n")
    with pytest.raises(DataFileError, match=text) as err:
        load_manifest(_write(tmp_path, body))
    assert err.value.key == key


def test_messages_quote_only_an_excerpt_of_a_data_file(tmp_path):
    """A CSV whose bad line is 10 000 characters long: the message quotes at most a short excerpt."""
    (tmp_path / "data").mkdir()
    (tmp_path / "data" / "t.csv").write_text("f_hz\n" + "x" * 10000 + "\n")
    with pytest.raises(DataFileError, match="non-numeric") as err:
        load_manifest(_write(tmp_path, '[[prototype]]\nname = "p"\n[[prototype.modal]]\nfile = "t.csv"\n'))
    assert len(str(err.value)) < 200 and err.value.line == 2


def test_a_device_or_a_folder_is_not_read(tmp_path):
    (tmp_path / "data").mkdir()
    (tmp_path / "data" / "sub").mkdir()
    with pytest.raises(DataFileError, match="is a folder, not a regular file"):
        load_manifest(_write(tmp_path, '[[prototype]]\nname = "p"\n[[prototype.modal]]\nfile = "sub"\n'))
    with pytest.raises(DataFileError, match="not a regular file"):
        load_manifest(tmp_path / "data")

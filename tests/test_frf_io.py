"""FRF files (CSV, UFF 58) and transfer-function JSON: round trips and clear errors."""

from __future__ import annotations

import json
import math

import control
import numpy as np
import pytest

from avc.errors import DataFileError
from avc.io.frf import read_frf, write_frf
from avc.io.tfjson import read_tf_json, write_tf_json


@pytest.fixture
def frd():
    # A two-mode mechanical transfer function on a log grid (any stable TF will do).
    g = control.tf([1.0, 2e3], [1.0, 6.0, 1e6]) + control.tf([3e5], [1.0, 40.0, 4e7])
    return control.frd(g, 2 * np.pi * np.geomspace(10.0, 3000.0, 300))


@pytest.mark.parametrize("suffix", [".csv", ".uff", ".unv"])
def test_round_trip_is_exact(tmp_path, frd, suffix):
    # CSV writes 17 significant digits and UFF 58 binary doubles: both round-trip exactly.
    path = write_frf(tmp_path / f"h{suffix}", frd)
    back = read_frf(path)
    assert np.array_equal(back.omega, frd.omega)                      # rad/s, as python-control
    assert np.array_equal(back.frdata, frd.frdata)


def test_csv_layout_and_comments(tmp_path):
    path = tmp_path / "h.csv"
    path.write_text("# measured on prototype 3\n\nfreq_hz,re,im\n# a comment inside\n"
                    "10,1.5,-0.5\n20, 2.0 ,0\n")
    frd = read_frf(path)
    assert np.allclose(frd.omega, 2 * math.pi * np.array([10.0, 20.0]), rtol=1e-15)
    assert np.allclose(frd.frdata[0, 0], [1.5 - 0.5j, 2.0])
    write_frf(tmp_path / "o.csv", frd)
    assert (tmp_path / "o.csv").read_text().splitlines()[0] == "freq_hz,re,im"


@pytest.mark.parametrize("body, line, words", [
    ("freq_hz,re,im\n10,1,0\n20,abc,0\n", 3, "non-numeric re"),
    ("freq_hz,re,im\n10,1,0\n20,1\n", 3, "expected 3 columns"),
    ("freq_hz,re,im\n10,1,0\n20,1,0,4\n", 3, "expected 3 columns"),
    ("freq_hz,re,im\n10,1,0\n20,nan,0\n", 3, "finite"),
    ("freq_hz,re,im\n10,1,0\n20,1,inf\n", 3, "finite"),
    ("# c\nfreq_hz,re,im\n10,1,0\n10,1,0\n", 4, "duplicate frequency"),
    ("freq_hz,re,im\n10,1,0\n30,1,0\n20,1,0\n", 4, "must increase"),
    ("freq_hz,re,im\n-1,1,0\n", 2, "non-negative"),
    ("frequency,real,imag\n10,1,0\n", 1, "expected header"),
])
def test_csv_errors_name_file_and_line(tmp_path, body, line, words):
    path = tmp_path / "bad.csv"
    path.write_text(body)
    with pytest.raises(DataFileError) as info:
        read_frf(path)
    assert info.value.line == line
    assert str(info.value).startswith(f"{path}:{line}: ")
    assert words in str(info.value)


def test_csv_empty_and_missing(tmp_path):
    (tmp_path / "e.csv").write_text("# nothing\n")
    with pytest.raises(DataFileError, match="empty FRF file"):
        read_frf(tmp_path / "e.csv")
    (tmp_path / "h.csv").write_text("freq_hz,re,im\n")
    with pytest.raises(DataFileError, match="no data rows"):
        read_frf(tmp_path / "h.csv")
    with pytest.raises(DataFileError, match="not found"):
        read_frf(tmp_path / "missing.csv")


def test_uff_without_dataset_58(tmp_path):
    import pyuff
    path = tmp_path / "nodes.uff"
    pyuff.UFF(str(path)).write_sets(
        [pyuff.prepare_15(node_nums=[1], def_cs=[0], disp_cs=[0], color=[1],
                          x=[0.0], y=[0.0], z=[0.0])], mode="add")
    with pytest.raises(DataFileError, match="no dataset 58") as info:
        read_frf(path)
    assert info.value.file == str(path)


def test_tf_json_round_trip_with_extra_keys(tmp_path):
    tf = control.tf([5.801e6, 1.4e8, 1.6e12], [1.0, 13.96, 2.585e5])
    path = write_tf_json(tmp_path / "fit.json", tf, poles=[[-6.98, 508.4]], fit_percent=99.1)
    doc = json.loads(path.read_text())
    assert doc["num"] == [5.801e6, 1.4e8, 1.6e12] and doc["den"] == [1.0, 13.96, 2.585e5]
    assert doc["poles"] == [[-6.98, 508.4]] and doc["fit_percent"] == 99.1
    back = read_tf_json(path)
    assert np.array_equal(back.num[0][0], tf.num[0][0])
    assert np.array_equal(back.den[0][0], tf.den[0][0])


def test_tf_json_keeps_the_signal_names_and_reads_files_without_them(tmp_path):
    """The fit JSON stores the input and output names (and a system name python-control did not make
    up) and restores them as input_labels/output_labels; a file of an earlier release, without names,
    still loads, with python-control's generic names."""
    from avc import api
    frd = control.frd(control.tf([5e6], [1.0, 20.0, 4e6]) (1j * np.geomspace(100, 1e4, 60)),
                      np.geomspace(100, 1e4, 60), inputs="actuator", outputs="sensor", name="plate")
    rom = api.fit(frd, poles=2, progress=False)
    path = write_tf_json(tmp_path / "fit.json", rom.tf, **rom.to_dict())
    doc = json.loads(path.read_text())
    assert doc["inputs"] == ["actuator"] and doc["outputs"] == ["sensor"] and doc["name"] == "plate$fit"
    back = read_tf_json(path)
    assert back.input_labels == ["actuator"] and back.output_labels == ["sensor"] and back.name == "plate$fit"
    np.testing.assert_array_equal(back.den[0][0], rom.tf.den[0][0])
    plain = write_tf_json(tmp_path / "plain.json", control.tf([1.0], [1.0, 1.0]))
    assert "name" not in json.loads(plain.read_text())           # python-control's sys[k] is no name
    old = tmp_path / "old.json"
    old.write_text(json.dumps({"num": doc["num"], "den": doc["den"], "fit_percent": 99.0}))
    loaded = read_tf_json(old)
    assert loaded.input_labels == ["u[0]"] and loaded.output_labels == ["y[0]"]
    np.testing.assert_array_equal(loaded.num[0][0], back.num[0][0])


@pytest.mark.parametrize("text, key, words", [
    ('{"num": [1], "den": [1, 2], "inputs": "actuator"}', "inputs", "a list of one signal name"),
    ('{"num": [1], "den": [1, 2], "outputs": ["a", "b"]}', "outputs", "a list of one signal name"),
    ('{"num": [1], "den": [1, 2], "outputs": [""]}', "outputs", "a list of one signal name"),
    ('{"num": [1], "den": [1, 2], "name": 3}', "name", "the system's name"),
    ('{"den": [1, 2]}', "num", "missing key"),
    ('{"num": [1], "den": "1 2"}', "den", "non-empty list"),
    ('{"num": [1, "x"], "den": [1, 2]}', "num[1]", "finite number"),
    ('{"num": [1], "den": [0, 2]}', "den", "leading denominator"),
    ('{"num": [1], "den": []}', "den", "non-empty list"),
])
def test_tf_json_errors_name_file_and_key(tmp_path, text, key, words):
    path = tmp_path / "tf.json"
    path.write_text(text)
    with pytest.raises(DataFileError) as info:
        read_tf_json(path)
    assert info.value.key == key and info.value.file == str(path)
    assert words in str(info.value)


def test_tf_json_invalid_json_names_line(tmp_path):
    path = tmp_path / "tf.json"
    path.write_text('{\n "num": [1],\n "den": [1, 2,]\n}')
    with pytest.raises(DataFileError, match="invalid JSON") as info:
        read_tf_json(path)
    assert info.value.line == 3


def test_reads_ascii_even_spaced_uff(tmp_path):
    # A dataset 58 as measurement software writes it (ASCII, even abscissa, no x column):
    # frequencies rebuilt from min and increment; ASCII keeps 12 significant digits.
    import pyuff
    f = np.linspace(1.0, 100.0, 100)
    h = 1.0 / (1.0 + 1j * f)
    dset = pyuff.prepare_58(func_type=4, rsp_node=1, rsp_dir=1, ref_node=1, ref_dir=1,
                            ord_data_type=6, abscissa_spacing=1, abscissa_spec_data_type=18,
                            ordinate_spec_data_type=0, orddenom_spec_data_type=0,
                            z_axis_spec_data_type=0, data=h, x=f, id1="shaker",
                            rsp_ent_name="tip", ref_ent_name="base")
    path = tmp_path / "even.unv"
    pyuff.UFF(str(path)).write_sets([dset], mode="add")
    frd = read_frf(path)
    assert np.allclose(frd.omega, 2 * math.pi * f, rtol=1e-12)
    assert np.allclose(frd.frdata[0, 0], h, rtol=1e-10)

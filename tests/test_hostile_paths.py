"""Files read (issue 16, items 3 and 8): regular files only, sizes capped, paths confined, no echo.

Every reader of avc.io is given a folder, a device (``/dev/zero``, which would be read for ever),
a FIFO (which would block), a broken link and a file above the size limit, directly and through
a symbolic link: each is refused with a one-line user error naming the file, before any byte is
read.  Data paths named in a manifest resolve relative to it and stay in its folder
(:func:`avc.io.files.resolve_under`).  Messages quote at most a short excerpt of a file.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from avc.circuits.decks import check_include_file
from avc.errors import DataFileError, InvalidRequestError, ModelFileError, UserError, excerpt
from avc.io.files import read_bytes, resolve_under
from avc.io.frf import read_frf
from avc.io.limits import ResourceLimitError
from avc.io.matrices import read_matrices
from avc.io.model import load_model
from avc.io.tfjson import read_tf_json

ROOT = Path(__file__).resolve().parent.parent
READERS = {"model": (load_model, ".toml"), "frf": (read_frf, ".csv"), "uff": (read_frf, ".uff"),
           "fit": (read_tf_json, ".json"), "npz": (read_matrices, ".npz"),
           "include": (check_include_file, ".lib")}


def _specials(folder: Path, suffix: str) -> dict:
    """Paths that are not regular files, each also behind a symbolic link with the reader's suffix."""
    fifo = folder / f"fifo{suffix}"
    os.mkfifo(fifo)
    (folder / f"dir{suffix}").mkdir()
    out = {"folder": folder / f"dir{suffix}", "fifo": fifo, "device": Path("/dev/zero")}
    for name, target in list(out.items()):
        link = folder / f"link_{name}{suffix}"
        link.symlink_to(target)
        out[f"link to {name}"] = link
    broken = folder / f"broken{suffix}"
    broken.symlink_to(folder / "nowhere")
    out["broken link"] = broken
    return out


@pytest.mark.parametrize("reader", sorted(READERS))
def test_readers_open_regular_files_only(reader, tmp_path):
    """Item 8: a folder, a FIFO, /dev/zero (also behind links) and a broken link: refused at once,
    'is a folder / a FIFO / a device, not a regular file', not 'not found'."""
    fn, suffix = READERS[reader]
    for what, path in _specials(tmp_path, suffix).items():
        with pytest.raises(UserError) as info:
            fn(path)
        msg = str(info.value)
        assert str(path) in msg and "\n" not in msg
        if what == "broken link":
            assert "broken symbolic link" in msg
        else:
            assert "not a regular file" in msg and {"folder": "a folder", "fifo": "a FIFO",
                                                     "device": "a device"}[what.split()[-1]] in msg


def test_the_cli_refuses_devices_through_links_at_once(tmp_path):
    """The issue's case: a symbolic link to /dev/zero as the model, deck and fit JSON (before, read
    until 3 GB): exit 2 within seconds, one line."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    for name, args in (("m.toml", ["modal"]), ("d.cir", ["spice"]), ("f.json", ["margins"])):
        (tmp_path / name).symlink_to("/dev/zero")
        r = subprocess.run([sys.executable, "-m", "avc", *args, name], cwd=tmp_path, env=env,
                           capture_output=True, text=True, timeout=60)
        assert r.returncode == 2 and "a device, not a regular file" in r.stderr, r.stderr
        assert len(r.stderr.strip().splitlines()) == 1


def test_size_limit_is_checked_before_reading(tmp_path, monkeypatch):
    """A file above its limit (AVC_MAX_TEXT_BYTES for a text parsed whole, AVC_MAX_FILE_BYTES for
    numeric data) is refused with the limit named (a sparse 10 GB file without reading it)."""
    big = tmp_path / "big.csv"
    with open(big, "wb") as fh:
        fh.truncate(10 * 2**30)
    with pytest.raises(ResourceLimitError, match="AVC_MAX_TEXT_BYTES"):
        read_frf(big)
    with pytest.raises(ResourceLimitError, match="AVC_MAX_FILE_BYTES"):
        read_matrices(big.rename(tmp_path / "big.npz"))
    small = tmp_path / "small.toml"
    small.write_text("x" * 2000)
    monkeypatch.setenv("AVC_MAX_TEXT_BYTES", "1000")
    with pytest.raises(ResourceLimitError, match="2,000 bytes"):
        load_model(small)
    monkeypatch.setenv("AVC_MAX_FILE_BYTES", "abc")
    with pytest.raises(InvalidRequestError, match="AVC_MAX_FILE_BYTES"):
        read_bytes(small)


def test_undecodable_text_names_the_line(tmp_path):
    path = tmp_path / "m.toml"
    path.write_bytes(b"[model]\nname = 'x'\n# caf\xe9\n")
    with pytest.raises(ModelFileError) as info:
        load_model(path)
    assert info.value.line == 3 and "not UTF-8" in str(info.value)


@pytest.mark.parametrize("value", ["../../../../etc/passwd", "/etc/passwd", "sub/../../x.csv",
                                   "link/inside.csv", 5, None, ["a.csv"], ""])
def test_manifest_data_paths_stay_in_the_manifest_folder(value, tmp_path):
    """Item 3: a data path that is not a string, absolute, or leads outside the manifest's folder
    (also through a link) is refused with the key named; an explicit option allows outside paths."""
    manifest = tmp_path / "m" / "manifest.toml"
    manifest.parent.mkdir()
    manifest.write_text("")
    (manifest.parent / "link").symlink_to(tmp_path)
    with pytest.raises(DataFileError) as info:
        resolve_under(manifest, value, "prototype.p.frf[0].file")
    assert "prototype.p.frf[0].file" in str(info.value) and str(manifest) in str(info.value)
    assert "root:" not in str(info.value)
    if isinstance(value, str) and value:
        assert resolve_under(manifest, value, "k", allow_outside=True) == manifest.parent / value
    assert resolve_under(manifest, "data/f.csv", "k") == manifest.parent / "data" / "f.csv"


def test_messages_quote_only_a_short_excerpt(tmp_path):
    """A file that is not what it should be is named, and at most 40 characters of it are quoted."""
    secret = "s3cr3t-" * 40
    path = tmp_path / "x.csv"
    path.write_text(secret + "\n1,2,3\n")
    with pytest.raises(DataFileError) as info:
        read_frf(path)
    assert len(str(info.value)) < len(str(path)) + 120 and secret[:60] not in str(info.value)
    assert excerpt("a\nb\x1b[2J" + "x" * 100) == "'a\\nb\\x1b[2J" + "x" * 33 + "...'"


@settings(max_examples=150, deadline=None)
@given(data=st.binary(max_size=400), kind=st.sampled_from(sorted(READERS)))
def test_readers_raise_only_user_errors_on_garbage(data, kind, tmp_path_factory):
    """Property: any bytes given to any reader give a result or a UserError, never another
    exception (a traceback)."""
    fn, suffix = READERS[kind]
    path = tmp_path_factory.mktemp("g") / f"garbage{suffix}"
    path.write_bytes(data)
    try:
        fn(path)
    except UserError:
        pass


@settings(max_examples=100, deadline=None)
@given(rows=st.lists(st.tuples(st.floats(allow_nan=True), st.floats(allow_nan=True),
                               st.floats(allow_nan=True)), max_size=12),
       header=st.sampled_from(["freq_hz,re,im", "freq_hz,re", "f,re,im", ""]))
def test_frf_csv_reader_accepts_exactly_valid_tables(rows, header, tmp_path_factory):
    """Property: the CSV reader returns an FRF only for the documented layout (header, finite
    non-negative increasing frequencies up to 1e12 Hz, magnitudes within 1e-60..1e60), else a
    DataFileError naming the file."""
    import math
    path = tmp_path_factory.mktemp("f") / "f.csv"
    path.write_text(header + "\n" + "".join(f"{a!r},{b!r},{c!r}\n" for a, b, c in rows))
    f = [r[0] for r in rows]
    mags = [math.hypot(r[1], r[2]) for r in rows if math.isfinite(r[1]) and math.isfinite(r[2])]
    valid = (header == "freq_hz,re,im" and rows and all(math.isfinite(v) for r in rows for v in r)
             and all(0 <= x <= 1e12 for x in f) and all(b > a for a, b in zip(f, f[1:]))
             and all(m == 0 or 1e-60 <= m <= 1e60 for m in mags))
    try:
        frd = read_frf(path)
    except DataFileError as exc:
        assert not valid and str(path) in str(exc)
        return
    assert valid and len(frd.omega) == len(rows)

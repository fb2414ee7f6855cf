"""Safe input and output: regular files only, sizes capped, outputs committed whole or not at all.

Reading
    :func:`read_bytes` and :func:`read_text` open regular files only (a folder, a device such as
    ``/dev/zero``, a FIFO or a socket is refused, also behind a symbolic link) and refuse a file
    above the ``file_bytes`` limit (:mod:`avc.io.limits`) before reading it; undecodable text is
    refused with the line of the first bad byte.  :func:`check_regular` does the same checks for
    a library that opens the file by name.  :func:`resolve_under` resolves a data path named in a
    file (a manifest) relative to that file's folder and keeps it inside the folder.

Writing
    Every writer goes through :func:`atomic_path` or :func:`atomic_write`: a temporary file beside
    the target, moved onto it when complete.  A command that writes several outputs declares them
    in an :class:`Outputs` transaction before any work: each path is checked (not a folder, not a
    device, not one of the command's inputs, the folder writable), the writes are staged, and all
    of them are moved into place together when the command succeeds, or none.  A folder output
    (a report) is replaced only if avc wrote it: it holds a marker (:data:`MARKER`) with the
    SHA-256 of every file avc put there, and nothing else.
"""

from __future__ import annotations

import contextlib
import contextvars
import hashlib
import json
import os
import shutil
import stat
import tempfile
from pathlib import Path

from avc.errors import DataFileError, InvalidRequestError, excerpt

#: the marker of a folder avc wrote (kind, status, SHA-256 of every file, signature)
MARKER = ".avc-folder.json"

_ACTIVE: contextvars.ContextVar = contextvars.ContextVar("avc_outputs", default=None)


# --- reading ------------------------------------------------------------------------------------

def _as_path(path, what, error) -> Path:
    if isinstance(path, (str, os.PathLike)) and str(path) and "\0" not in str(path):
        return Path(path)
    raise error(f"expected a file name for the {what}, got {excerpt(repr(path))}")


def _kind(mode) -> str:
    if stat.S_ISDIR(mode):
        return "a folder"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    if stat.S_ISFIFO(mode):
        return "a FIFO (named pipe)"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"


def _stat_regular(p: Path, what: str, error):
    try:
        st = os.stat(p)
    except FileNotFoundError:
        if os.path.islink(p):
            raise error(f"the {what} is a broken symbolic link", file=p) from None
        raise error(f"{what} not found", file=p) from None
    except NotADirectoryError:
        raise error(f"{what} not found (a part of the path is not a folder)", file=p) from None
    except OSError as exc:
        raise error(f"cannot read the {what} ({exc.strerror})", file=p) from None
    if not stat.S_ISREG(st.st_mode):
        raise error(f"the {what} is {_kind(st.st_mode)}, not a regular file", file=p)
    return st


def check_regular(path, what: str = "file", error=DataFileError, limit: str = "file_bytes") -> Path:
    """Check that ``path`` is a regular file within the size limit, for a library that opens it.

    ``limit`` names the size limit of :mod:`avc.io.limits`: ``file_bytes`` for numeric data,
    ``text_bytes`` for a text parsed whole into Python objects.

    Raises
    ------
    UserError
        ``error`` (a :class:`~avc.errors.UserError` class) naming the file: not found, a folder,
        a device or FIFO, unreadable; :class:`~avc.io.limits.ResourceLimitError` above the
        ``file_bytes`` limit.
    """
    from avc.io import limits
    p = _as_path(path, what, error)
    st = _stat_regular(p, what, error)
    limits.check(limit, st.st_size, f"reading the {what}", file=p)
    _note_input(p)
    return p


def read_bytes(path, what: str = "file", error=DataFileError, limit: str = "file_bytes") -> bytes:
    """The bytes of a regular file, at most the size limit ``limit`` (see :func:`check_regular`)."""
    from avc.io import limits
    p = check_regular(path, what, error, limit)
    cap = int(limits.limit(limit))
    try:
        fd = os.open(p, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except OSError as exc:
        raise error(f"cannot read the {what} ({exc.strerror})", file=p) from None
    try:
        mode = os.fstat(fd).st_mode          # the file opened is the file checked
        if not stat.S_ISREG(mode):
            raise error(f"the {what} is {_kind(mode)}, not a regular file", file=p)
        chunks, size = [], 0
        while size <= cap:
            chunk = os.read(fd, min(1 << 20, cap + 1 - size))
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
    except OSError as exc:
        raise error(f"cannot read the {what} ({exc.strerror})", file=p) from None
    finally:
        os.close(fd)
    limits.check(limit, size, f"reading the {what}", file=p)
    return b"".join(chunks)


def decode_text(data: bytes, file=None, what: str = "file", error=DataFileError) -> str:
    """UTF-8 text of ``data`` (a byte-order mark is dropped); the line of the first bad byte."""
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        raise error(f"the {what} is not UTF-8 text (byte 0x{data[exc.start]:02x})",
                    file=file, line=line) from None


def read_text(path, what: str = "file", error=DataFileError, limit: str = "text_bytes") -> str:
    """The UTF-8 text of a regular file within ``limit`` (see :func:`read_bytes`, :func:`decode_text`)."""
    return decode_text(read_bytes(path, what, error, limit), path, what, error)


def resolve_under(base_file, value, key: str, error=DataFileError, allow_outside: bool = False) -> Path:
    """The path of a data file named by ``key = value`` in ``base_file`` (e.g. a manifest).

    A relative path is taken from ``base_file``'s folder.  Unless ``allow_outside`` (an explicit
    option of the command), the path must be relative and stay inside that folder once symbolic
    links and ``..`` are resolved.

    Raises
    ------
    UserError
        ``error`` naming ``base_file`` and ``key``: not a string, absolute, or leading outside.
    """
    if not isinstance(value, str) or not value or "\0" in value:
        raise error(f"expected a file name (a string), got {excerpt(repr(value))}",
                    file=base_file, key=key)
    base = Path(base_file).resolve().parent
    target = Path(value)
    if not allow_outside:
        if target.is_absolute():
            raise error(f"{excerpt(value)} is an absolute path: name a file in the folder of "
                        f"{Path(base_file).name} (relative to it)", file=base_file, key=key)
        if not (base / target).resolve().is_relative_to(base):
            raise error(f"{excerpt(value)} leads outside the folder of {Path(base_file).name}: "
                        "the data files must be in that folder or below it", file=base_file, key=key)
    return base / target


# --- writing --------------------------------------------------------------------------------------

def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _check_target(path: Path, key=None) -> None:
    """An existing output must be a regular file (or a symbolic link, which is replaced)."""
    if os.path.islink(path):
        return
    if path.is_dir():
        raise InvalidRequestError("is a folder; give a file name", file=path, key=key)
    if path.exists() and not path.is_file():
        raise InvalidRequestError(f"exists and is {_kind(path.stat().st_mode)}, not a regular "
                                  "file: it is not replaced", file=path, key=key)


@contextlib.contextmanager
def atomic_path(path, suffix=None):
    """Yield a temporary path beside ``path``; move it onto ``path`` on success.

    The temporary file is removed if the block raises, and ``path`` is left as it was.  Inside
    an :class:`Outputs` transaction that declared ``path``, the file is only staged: it is moved
    into place with the command's other outputs when the transaction commits.

    Examples
    --------
    >>> import numpy as np, tempfile, os
    >>> d = tempfile.mkdtemp()
    >>> with atomic_path(os.path.join(d, "a.npy")) as tmp:
    ...     np.save(tmp, np.zeros(3))
    >>> os.path.exists(os.path.join(d, "a.npy"))
    True
    """
    path = Path(path)
    tx = _ACTIVE.get()
    if tx is not None and tx.declares(path):
        with tx.stage(path, suffix) as tmp:
            yield tmp
        return
    _check_target(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix or path.suffix,
                               dir=str(path.parent))
    os.close(fd)
    try:
        yield Path(tmp)
        # mkstemp creates the file private (0600); give it the permissions of an ordinary new file
        with contextlib.suppress(FileNotFoundError):
            os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def atomic_write(path, data, encoding="utf-8"):
    """Write ``data`` (str or bytes) to ``path`` atomically."""
    with atomic_path(path) as tmp:
        if isinstance(data, bytes):
            tmp.write_bytes(data)
        else:
            tmp.write_text(data, encoding=encoding)
    return Path(path)


def _note_input(path: Path) -> None:
    tx = _ACTIVE.get()
    if tx is not None:
        tx.inputs.append(Path(path))


def _same_file(a: Path, b: Path) -> bool:
    try:
        return os.path.samefile(a, b)
    except OSError:
        return os.path.realpath(a) == os.path.realpath(b)


def _writable_folder(folder: Path, key) -> None:
    """``folder`` exists and takes a new file, or could be created (probed, nothing left)."""
    anc = folder
    while not anc.exists():
        if anc.parent == anc:
            break
        anc = anc.parent
    if not anc.is_dir():
        raise InvalidRequestError(f"{anc} is not a folder: cannot write there", file=folder, key=key)
    try:
        probe = tempfile.mkdtemp(prefix=".avc-probe-", dir=anc)
        os.rmdir(probe)
    except OSError as exc:
        raise InvalidRequestError(f"cannot write in {anc} ({exc.strerror})", file=folder,
                                  key=key) from None


class Outputs:
    """The outputs of one command, checked before the work and committed together or not at all.

    Parameters
    ----------
    inputs : sequence of path, optional
        Files the command reads; an output naming one of them is refused.  Files read through
        :func:`read_bytes`, :func:`read_text` or :func:`check_regular` inside the ``with`` block
        are added, and checked again before the commit.

    Examples
    --------
    >>> import tempfile, os
    >>> d = tempfile.mkdtemp()
    >>> with Outputs() as out:
    ...     a = out.file(os.path.join(d, "a.txt"), "-o")
    ...     _ = atomic_write(a, "first")                 # staged, not yet in place
    ...     os.path.exists(a)
    False
    >>> open(a).read()
    'first'
    """

    def __init__(self, inputs=()):
        self.inputs = [Path(p) for p in inputs if p is not None]
        self._files: dict[str, dict] = {}        # absolute target -> {key, check, staged tmp}
        self._folders: list[FolderOutput] = []
        self._created: list[Path] = []          # folders made for the outputs, removed on failure
        self._token = None

    # declaring
    def file(self, path, key: str, suffixes=None, replace_if=None):
        """Declare the output file ``path`` (given by option ``key``); returns it as a Path.

        ``suffixes`` lists the accepted suffixes (``(".png",)``); ``replace_if(path) -> str``
        returns why an existing file must not be replaced (``""`` if it may be).
        ``None`` is passed through (an option that was not given).
        """
        if path is None:
            return None
        path = _as_path(path, f"output {key}", InvalidRequestError)
        if suffixes and path.suffix.lower() not in suffixes:
            raise InvalidRequestError(f"expected a file ending in {' or '.join(suffixes)}, got "
                                      f"{excerpt(path.name)}", key=key)
        _check_target(path, key)
        self._refuse_inputs(path, key)
        target = os.path.abspath(path)
        for other, spec in self._files.items():
            if _same_file(Path(other), Path(target)):
                raise InvalidRequestError(f"names the same file as {spec['key']}", file=path, key=key)
        if replace_if is not None and path.exists():
            why = replace_if(path)
            if why:
                raise InvalidRequestError(f"exists and {why}: it is not replaced; give another "
                                          f"{key} or remove it", file=path, key=key)
        _writable_folder(path.parent.absolute(), key)
        self._files[target] = {"key": key, "tmp": None}
        return path

    def folder(self, path, kind: str, key: str = "--out") -> "FolderOutput":
        """Declare the output folder ``path`` written by ``avc KIND`` (see :class:`FolderOutput`)."""
        folder = FolderOutput(self, Path(path), kind, key)
        for other in self._folders:
            if _same_file(other.path, folder.path):
                raise InvalidRequestError("given twice", file=path, key=key)
        self._folders.append(folder)
        return folder

    def declares(self, path) -> bool:
        return os.path.abspath(path) in self._files

    def _refuse_inputs(self, path: Path, key) -> None:
        for src in self.inputs:
            if _same_file(path, src):
                raise InvalidRequestError(f"names an input of this command ({src}); give "
                                          "another file", file=path, key=key)

    # staging
    def _make_folder(self, folder: Path) -> None:
        missing = []
        while not folder.exists():
            missing.append(folder)
            folder = folder.parent
        for f in reversed(missing):
            f.mkdir()
            self._created.append(f)

    @contextlib.contextmanager
    def stage(self, path, suffix=None):
        """A temporary file for the declared ``path``, moved into place at the commit."""
        path = Path(path)
        spec = self._files[os.path.abspath(path)]
        self._make_folder(path.parent.absolute())
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix or path.suffix,
                                   dir=str(path.parent))
        os.close(fd)
        try:
            yield Path(tmp)
            os.chmod(tmp, 0o666 & ~_umask())
        except BaseException:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(tmp)
            raise
        if spec["tmp"] is not None:           # written twice: the last one counts
            with contextlib.suppress(FileNotFoundError):
                os.unlink(spec["tmp"])
        spec["tmp"] = Path(tmp)

    # committing
    def __enter__(self):
        self._token = _ACTIVE.set(self)
        return self

    def __exit__(self, exc_type, exc, tb):
        _ACTIVE.reset(self._token)
        if exc_type is None:
            self.commit()
        else:
            self.discard()
        return False

    def discard(self) -> None:
        """Remove every staged file and folder and the folders made for them."""
        for spec in self._files.values():
            if spec["tmp"] is not None:
                with contextlib.suppress(FileNotFoundError):
                    os.unlink(spec["tmp"])
                spec["tmp"] = None
        for folder in self._folders:
            folder.discard()
        for f in reversed(self._created):
            with contextlib.suppress(OSError):
                f.rmdir()
        self._created = []

    def commit(self) -> None:
        """Move every staged output into place; on any failure put the old ones back."""
        try:
            moves = []
            for target, spec in self._files.items():
                if spec["tmp"] is not None:
                    self._refuse_inputs(Path(target), spec["key"])
                    moves.append((spec["tmp"], Path(target)))
            for folder in self._folders:
                moves += folder.prepare()
        except BaseException:
            self.discard()
            raise
        _move_all(moves)
        for spec in self._files.values():
            spec["tmp"] = None
        self._created = []


def _move_all(moves) -> None:
    """``os.replace`` every (staged, target); targets that existed are restored if one move fails."""
    done = []
    try:
        for staged, target in moves:
            backup = None
            if os.path.lexists(target):
                backup = target.with_name(f".{target.name}.avc-old-{os.getpid()}-{len(done)}")
                os.replace(target, backup)
            done.append([target, backup, False])
            os.replace(staged, target)
            done[-1][2] = True
    except BaseException:
        for target, backup, placed in reversed(done):
            if placed:
                _remove(target)
            if backup is not None:
                os.replace(backup, target)
        for staged, _target in moves:
            _remove(staged)
        raise
    for _target, backup, _placed in done:
        if backup is not None:
            _remove(backup)


def _remove(path: Path) -> None:
    if os.path.isdir(path) and not os.path.islink(path):
        shutil.rmtree(path, ignore_errors=True)
    else:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(path)


# --- folders avc owns -------------------------------------------------------------------------------

def _listing(folder: Path) -> dict:
    """{relative posix path: entry type} of everything in ``folder`` but the marker."""
    out = {}
    for root, dirs, files in os.walk(folder):
        for name in dirs + files:
            p = Path(root, name)
            rel = p.relative_to(folder).as_posix()
            if rel == MARKER:
                continue
            if p.is_symlink():
                out[rel] = "link"
            elif p.is_dir():
                out[rel] = "dir"
            else:
                out[rel] = "file"
    return out


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _signature(kind: str, status: str, files: dict) -> str:
    text = json.dumps({"kind": kind, "status": status, "files": files}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()


def write_marker(folder, kind: str, status: str = "ok") -> dict:
    """Write :data:`MARKER` in ``folder``: the SHA-256 of every file there and their signature."""
    folder = Path(folder)
    entries = _listing(folder)
    if any(t == "link" for t in entries.values()):
        raise InvalidRequestError("a folder avc writes holds no symbolic links", file=folder)
    files = {rel: _sha256(folder / rel) for rel, t in sorted(entries.items()) if t == "file"}
    doc = {"written_by": "avc", "kind": kind, "status": status, "files": files,
           "signature": _signature(kind, status, files)}
    (folder / MARKER).write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")
    return doc


def folder_owner(folder) -> dict | None:
    """The marker of a folder avc wrote and did not change since, ``None`` for a missing or empty
    folder; :class:`~avc.errors.InvalidRequestError` saying why it is not avc's otherwise."""
    folder = Path(folder)
    if not os.path.lexists(folder):
        return None
    if folder.is_symlink():
        raise InvalidRequestError("is a symbolic link; give the folder itself", file=folder)
    if not folder.is_dir():
        raise InvalidRequestError("exists and is not a folder", file=folder)
    entries = _listing(folder)
    marker = folder / MARKER
    if not entries and not marker.exists():
        return None
    if not marker.is_file():
        raise InvalidRequestError(f"is not a folder avc wrote (no {MARKER})", file=folder)
    try:
        doc = json.loads(marker.read_text(encoding="utf-8"))
        files, kind, status = doc["files"], doc["kind"], doc["status"]
        valid = doc["signature"] == _signature(kind, status, files)
    except (OSError, ValueError, KeyError, TypeError):
        valid = False
    if not valid:
        raise InvalidRequestError(f"its {MARKER} is not one avc wrote", file=folder)
    extra = sorted(rel for rel, t in entries.items() if t != "dir" and rel not in files)
    if extra:
        raise InvalidRequestError(f"holds files avc did not write there: "
                                  f"{', '.join(map(excerpt, extra[:3]))}"
                                  + (f" and {len(extra) - 3} more" if len(extra) > 3 else ""),
                                  file=folder)
    for rel, digest in files.items():
        if entries.get(rel) != "file" or _sha256(folder / rel) != digest:
            raise InvalidRequestError(f"{excerpt(rel)} was changed or removed since avc wrote it",
                                      file=folder)
    return doc


class FolderOutput:
    """A folder written whole by one command (``avc run --out DIR``, ``avc tolerance --out DIR``).

    Checked when declared: refused if it is the working folder or one of its parents, a file,
    or a folder avc did not write as ``avc KIND`` (:func:`folder_owner`), or if it holds an input.
    The command writes into :attr:`staging` (a temporary sibling); at the commit the marker is
    written with :attr:`status` and the staging folder replaces the old one.
    """

    def __init__(self, outputs: Outputs, path: Path, kind: str, key: str):
        self.outputs, self.path, self.kind, self.key = outputs, Path(path), kind, key
        self.status = "ok"
        self._staging: Path | None = None
        self.previous = self.check(self.path)

    def check(self, path: Path):
        """The marker of the folder that would be replaced (``None`` if new); refuse otherwise."""
        where = path.resolve()
        cwd = Path.cwd().resolve()
        if where == cwd or where in cwd.parents:
            raise InvalidRequestError("the folder would replace the working folder or one of its "
                                      "parents; give a new folder, e.g. --out report", key=self.key)
        try:
            doc = folder_owner(path)
        except InvalidRequestError as exc:
            raise InvalidRequestError(f"{exc.message}; the folder is replaced whole: give another "
                                      f"{self.key} or remove it", file=path, key=self.key) from None
        if doc is not None and doc["kind"] != self.kind:
            raise InvalidRequestError(f"was written by 'avc {doc['kind']}', not 'avc {self.kind}'; "
                                      f"give another {self.key}", file=path, key=self.key)
        for src in self.outputs.inputs:
            if Path(os.path.realpath(src)).is_relative_to(where):
                raise InvalidRequestError(f"holds an input of this command ({src}); give another "
                                          f"{self.key}", file=path, key=self.key)
        _writable_folder(where.parent, self.key)
        return doc

    def retarget(self, path) -> None:
        """Write to ``path`` instead (checked the same way)."""
        self.previous = self.check(Path(path))
        self.path = Path(path)

    @property
    def staging(self) -> Path:
        """The temporary folder the command writes into (made on first use)."""
        if self._staging is None:
            parent = self.path.absolute().parent
            self.outputs._make_folder(parent)
            self._staging = Path(tempfile.mkdtemp(prefix=f".{self.path.name}.tmp-", dir=parent))
        return self._staging

    def prepare(self) -> list:
        """Check the target again, write the marker; the (staging, target) move."""
        self.check(self.path)
        staging = self.staging
        write_marker(staging, self.kind, self.status)
        staging.chmod(0o777 & ~_umask())
        return [(staging, self.path.absolute())]

    def discard(self) -> None:
        if self._staging is not None:
            shutil.rmtree(self._staging, ignore_errors=True)
            self._staging = None

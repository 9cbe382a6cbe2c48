"""File I/O of plans and other outputs: atomic writes and checked reads (no knowledge of the plan format).

The ``mcdpr-plan/1`` format itself (``docs/formats.md``) is read and written by :mod:`.plan`.
"""

from __future__ import annotations

import os
import tempfile
import uuid
from pathlib import Path

from .errors import InputError, PlanFileError

__all__ = ["atomic_write_text", "atomic_write_bytes", "read_text", "sibling_temp_path", "check_output", "probe_folder"]


def atomic_write_bytes(path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically: a temporary file in the same folder, fsync, rename.

    An interrupted run never leaves a half-written file under the final name.
    """
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise PlanFileError(f"{path}: folder {folder} does not exist")
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=folder)
    try:
        os.fchmod(fd, 0o666 & ~_umask())          # mkstemp makes 0600; a plain open() would follow the umask
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    return path


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write_text(path, text: str) -> Path:
    """:func:`atomic_write_bytes` for UTF-8 text."""
    return atomic_write_bytes(path, text.encode("utf-8"))


def read_text(path) -> str:
    """The UTF-8 text of a file; :class:`PlanFileError` (exit status 2) naming the path otherwise."""
    path = Path(path)
    try:
        return path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise PlanFileError(f"{path}: no such plan file") from None
    except UnicodeDecodeError:
        raise PlanFileError(f"{path}: not a UTF-8 text file") from None
    except OSError as exc:
        raise PlanFileError(f"{path}: cannot read: {exc.strerror}") from None


def sibling_temp_path(out: Path, suffix: str) -> Path:
    """A fresh hidden name next to ``out`` for a writer that creates the file itself (so the umask
    applies); the caller renames it onto ``out`` when done."""
    return out.with_name(f".{out.stem}.{os.getpid()}.{uuid.uuid4().hex[:12]}{suffix}")


def check_output(path, suffixes: tuple[str, ...], *, what: str, inputs=()) -> Path:
    """Check an output file before any work is done; returns it as a Path.

    The name must end in one of ``suffixes`` (lower-case, with the dot), must not be an existing
    folder nor the same file as any of ``inputs``, and its folder must exist and accept a new file
    (probed by creating and removing a temporary file there).

    Raises
    ------
    InputError
        Naming ``what`` (e.g. ``"--plan-out"``) and the path, otherwise.
    """
    p = Path(path)
    if p.suffix.lower() not in suffixes:
        raise InputError(f"{what} {p}: the file name must end in {' or '.join(suffixes)}")
    if p.is_dir():
        raise InputError(f"{what} {p}: is a folder")
    for inp in inputs:
        if inp is not None and (p.resolve() == Path(inp).resolve()
                                or (p.exists() and Path(inp).exists() and os.path.samefile(p, inp))):
            raise InputError(f"{what} {p}: would overwrite the input file {inp}")
    folder = p.parent if str(p.parent) else Path(".")
    probe_folder(folder, what=f"{what} {p}")
    return p


def probe_folder(folder, *, what: str) -> None:
    """InputError naming ``what`` unless ``folder`` exists and a file can be created in it."""
    folder = Path(folder)
    if not folder.is_dir():
        raise InputError(f"{what}: folder {folder} does not exist")
    try:
        fd, tmp = tempfile.mkstemp(prefix=".mcdpr-probe.", dir=folder)
    except OSError as exc:
        raise InputError(f"{what}: cannot write in folder {folder} ({exc.strerror})") from None
    os.close(fd)
    os.unlink(tmp)

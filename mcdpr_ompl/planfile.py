"""File I/O of plans and other outputs: atomic writes and checked reads (no knowledge of the plan format).

The ``mcdpr-plan/1`` format itself (``docs/formats.md``) is read and written by :mod:`.plan`.
"""

from __future__ import annotations

import os
import tempfile
import uuid
from pathlib import Path

from .errors import PlanFileError

__all__ = ["atomic_write_text", "atomic_write_bytes", "read_text", "sibling_temp_path"]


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

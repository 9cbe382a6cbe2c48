"""Plan files: the ``mcdpr-plan/1`` JSON format of ``shared/reference/formats.md``, written atomically."""

from __future__ import annotations

import json
import math
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from .errors import PlanFileError

__all__ = ["FORMAT", "atomic_write_text", "atomic_write_bytes", "plan_to_json", "write_plan", "read_plan", "samples_arrays"]

FORMAT = "mcdpr-plan/1"
_REQUIRED = ("format", "scene", "planner", "robot", "waypoints", "samples", "segments", "stats")
_SAMPLE_KEYS = ("t", "segment", "bases", "platform", "mu")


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


def _jsonable(obj: Any):
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        if not math.isfinite(v):
            return None
        return v
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.bool_,)):
        return bool(obj)
    return obj


def plan_to_json(plan: dict) -> str:
    """Deterministic JSON text of a plan (numpy arrays converted, non-finite floats as null)."""
    return json.dumps(_jsonable(plan), indent=1, ensure_ascii=False, allow_nan=False) + "\n"


def write_plan(path, plan: dict) -> Path:
    """Write a plan file atomically (temporary file, then rename)."""
    return atomic_write_text(path, plan_to_json(plan))


def read_plan(path) -> dict:
    """Read a plan file and check its top-level structure.

    Raises
    ------
    PlanFileError
        (exit status 2) when the file is missing, not UTF-8 JSON, not ``mcdpr-plan/1`` or lacks keys.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise PlanFileError(f"{path}: no such plan file") from None
    except UnicodeDecodeError:
        raise PlanFileError(f"{path}: not a UTF-8 text file") from None
    except OSError as exc:
        raise PlanFileError(f"{path}: cannot read: {exc.strerror}") from None
    try:
        plan = json.loads(text)
    except json.JSONDecodeError as exc:
        raise PlanFileError(f"{path}: not valid JSON ({exc.msg} at line {exc.lineno})") from None
    if not isinstance(plan, dict):
        raise PlanFileError(f"{path}: a plan must be a JSON object")
    if plan.get("format") != FORMAT:
        raise PlanFileError(f"{path}: format: expected {FORMAT!r}, got {plan.get('format')!r}")
    missing = [k for k in _REQUIRED if k not in plan]
    if missing:
        raise PlanFileError(f"{path}: missing key(s) {', '.join(missing)}")
    if not isinstance(plan["samples"], dict):
        raise PlanFileError(f"{path}: samples: must be an object")
    missing = [k for k in _SAMPLE_KEYS if k not in plan["samples"]]
    if missing:
        raise PlanFileError(f"{path}: samples: missing key(s) {', '.join(missing)}")
    return plan


def samples_arrays(plan: dict, source: str = "plan") -> dict[str, np.ndarray]:
    """The plan's samples as numpy arrays with checked shapes (PlanFileError otherwise)."""
    s = plan["samples"]
    try:
        out = {
            "t": np.asarray(s["t"], dtype=np.float64),
            "segment": np.asarray(s["segment"], dtype=np.int64),
            "bases": np.asarray(s["bases"], dtype=np.float64),
            "platform": np.asarray(s["platform"], dtype=np.float64),
            "mu": np.asarray(s["mu"], dtype=np.float64),
        }
    except (TypeError, ValueError) as exc:
        raise PlanFileError(f"{source}: samples: not numeric arrays of consistent shape ({exc})") from None
    T = out["t"].shape[0] if out["t"].ndim == 1 else -1
    want = {"t": (T,), "segment": (T,), "bases": (T, 4, 3), "platform": (T, 3), "mu": (T,)}
    for k, shape in want.items():
        if out[k].shape != shape:
            raise PlanFileError(f"{source}: samples.{k}: expected shape {shape}, got {out[k].shape}")
    return out

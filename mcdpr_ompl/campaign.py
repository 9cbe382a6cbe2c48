"""Campaign execution: many independent runs, in this process, on a local process pool or on Dask.

This module knows nothing about planning. A *job* is a picklable call ``fn(*args)`` with a
``key`` (its run identity); :func:`run_jobs` executes jobs and reports each finished one as an
:class:`Outcome`, in the order they finish, through a callback in the calling process, which is
where every output is written (:class:`RunStore` appends it to ``runs.jsonl`` at once).

Executors
---------
- ``workers == 1`` and no ``timeout``: in this process, one job after the other.
- ``workers >= 1`` (with a ``timeout``, or ``workers > 1``): a :class:`pebble.ProcessPool` of
  ``workers`` *spawned* processes (each imports the package once and builds its own OMPL objects;
  OMPL's ``solve()`` holds the GIL, so threads would not plan in parallel). The pool survives a
  worker that dies: its job is run again by a fresh worker, at most ``retries`` more times, and then
  reported ``"crashed"``. A job running longer than ``timeout`` seconds is stopped (its worker is
  killed and replaced) and reported ``"timeout"``.
- ``dask="tcp://host:port"``: an existing :mod:`dask.distributed` cluster (optional dependency,
  ``pip install -e '.[cluster]'``). Jobs travel pickled, with their data (no shared disk needed);
  at most as many are in flight as the cluster has worker threads, so a job starts when it is
  submitted and ``timeout`` is counted from then; a job over it is cancelled and its worker
  restarted (a nanny is needed for that, as with ``dask worker``). A worker lost mid-job is the
  scheduler's business: it runs the job elsewhere up to ``distributed.scheduler.allowed-failures``
  times (default 3), then the job is reported ``"crashed"``.

The functions of the jobs must be importable by the workers (``mcdpr_ompl`` installed there).
"""

from __future__ import annotations

import json
import math
import multiprocessing
import os
import time
import uuid
from concurrent.futures import FIRST_COMPLETED, TimeoutError as FutureTimeout, wait
from dataclasses import dataclass
from os import PathLike
from pathlib import Path
from typing import Any, Callable, Iterable, Sequence

from .errors import InputError

__all__ = ["Job", "Outcome", "RunStore", "run_jobs", "STATUSES"]

#: Outcome statuses: the job returned, it ran over the timeout, its worker died every time.
STATUSES = ("done", "timeout", "crashed")
_POLL_S = 0.2


@dataclass(frozen=True)
class Job:
    """One run: ``fn(*args)``, identified by ``key`` (unique within a campaign)."""

    key: str
    fn: Callable
    args: tuple = ()


@dataclass(frozen=True)
class Outcome:
    """A finished job.

    key : the job's key; status : one of :data:`STATUSES`; value : what ``fn`` returned
    (``status == "done"``), else None; attempts : times the job was started (> 1 after a lost
    worker); detail : why it timed out or crashed ("" when done); elapsed_s [s] : wall clock of the
    run (the timeout for a timed-out run on the pool, from submission on Dask; NaN when crashed).
    """

    key: str
    status: str
    value: Any = None
    attempts: int = 1
    detail: str = ""
    elapsed_s: float = math.nan


# ---------------------------------------------------------------------------------- store
class RunStore:
    """An append-only JSON-lines file of finished runs, one object per line, keyed by ``"id"``.

    Every :meth:`append` writes one whole line with a single ``write`` on a file opened for
    appending and ``fsync``s it, so a campaign killed at any moment loses at most the runs in
    flight. :meth:`load` reads the lines back; a torn last line (a kill during the write) is
    dropped and cut off the file, so the next append starts a clean line. Lines repeating an
    ``id`` are ignored after the first.
    """

    def __init__(self, path: str | PathLike[str]):
        self.path = Path(path)

    def load(self) -> dict[str, dict]:
        """``{id: entry}`` of the stored runs, in file order; {} if the file does not exist."""
        try:
            data = self.path.read_bytes()
        except FileNotFoundError:
            return {}
        except OSError as exc:
            raise InputError(f"{self.path}: cannot read ({exc.strerror or exc})") from None
        out: dict[str, dict] = {}
        good = 0
        lines = data.split(b"\n")
        for i, line in enumerate(lines):
            last = i == len(lines) - 1
            if not line.strip():
                if not last:
                    good += len(line) + 1
                continue
            try:
                entry = json.loads(line)
                if not isinstance(entry, dict) or not isinstance(entry.get("id"), str):
                    raise ValueError("no id")
            except ValueError:
                if last:                       # torn by a kill mid-write: drop it
                    break
                raise InputError(f"{self.path}, line {i + 1}: not a run record; the file is not a campaign's "
                                 "runs.jsonl (move it away or choose another --out)") from None
            if last:                           # a complete object without its newline
                break
            out.setdefault(entry["id"], entry)
            good += len(line) + 1
        if good < len(data):
            with open(self.path, "r+b") as f:
                f.truncate(good)
                f.flush()
                os.fsync(f.fileno())
        return out

    def append(self, entry: dict) -> None:
        """Append one entry (must hold a string ``"id"``) as one fsynced line."""
        if not isinstance(entry.get("id"), str):
            raise ValueError("a run entry needs a string 'id'")
        line = (json.dumps(entry, allow_nan=False, separators=(",", ":")) + "\n").encode("utf-8")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
        try:
            os.write(fd, line)
            os.fsync(fd)
        finally:
            os.close(fd)

    def clear(self) -> None:
        """Remove the file (start a campaign afresh)."""
        try:
            self.path.unlink()
        except FileNotFoundError:
            pass


# ---------------------------------------------------------------------------------- execution
def _check(workers, timeout, retries):
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise InputError(f"workers: expected an integer >= 1, got {workers!r}")
    if timeout is not None and (isinstance(timeout, bool) or not isinstance(timeout, (int, float))
                                or not math.isfinite(timeout) or timeout <= 0):
        raise InputError(f"run timeout: expected a finite number of seconds > 0, got {timeout!r}")
    if isinstance(retries, bool) or not isinstance(retries, int) or retries < 0:
        raise InputError(f"retries: expected an integer >= 0, got {retries!r}")


def run_jobs(jobs: Sequence[Job], on_outcome: Callable[[Outcome], None], *, workers: int = 1,
             dask: str | None = None, timeout: float | None = None, retries: int = 2) -> None:
    """Run ``jobs`` and call ``on_outcome`` (in this process) as each one finishes.

    Parameters
    ----------
    jobs : Job sequence (keys unique).
    on_outcome : called once per job, in the order the jobs finish.
    workers : processes of the local pool (ignored with ``dask``).
    dask : address of a Dask scheduler, e.g. ``"tcp://127.0.0.1:8786"``.
    timeout [s] : wall-clock cap per job (None: none).
    retries : local pool: times a job whose worker died is started again before it is "crashed".

    An exception raised by ``on_outcome`` or a ``KeyboardInterrupt`` stops the campaign: jobs in
    flight are abandoned (their workers stopped) and the exception propagates.

    Raises
    ------
    InputError
        Bad arguments, duplicate keys, ``dask`` without :mod:`distributed` installed or a
        scheduler that cannot be reached.
    """
    _check(workers, timeout, retries)
    keys = [j.key for j in jobs]
    if len(set(keys)) != len(keys):
        raise InputError("campaign: two jobs have the same key")
    if not jobs:
        return
    if dask is not None:
        _run_dask(jobs, on_outcome, dask, timeout)
    elif workers == 1 and timeout is None:
        for j in jobs:
            t0 = time.perf_counter()
            value = j.fn(*j.args)
            on_outcome(Outcome(j.key, "done", value, 1, "", time.perf_counter() - t0))
    else:
        _run_pool(jobs, on_outcome, workers, timeout, retries)


def _run_pool(jobs, on_outcome, workers, timeout, retries):
    from concurrent.futures.process import BrokenProcessPool

    from pebble import ProcessExpired, ProcessPool

    def new_pool():
        return ProcessPool(max_workers=workers, context=multiprocessing.get_context("spawn"))

    pools = [new_pool()]
    pending: dict = {}
    try:
        def start(job, attempt):
            if not pools[-1].active:            # every worker was lost at once: pebble gave the pool up
                pools[-1].stop()
                pools.append(new_pool())
            fut = pools[-1].schedule(job.fn, args=list(job.args), timeout=timeout)
            pending[fut] = (job, attempt)

        for j in jobs:
            start(j, 1)
        while pending:
            done, _ = wait(list(pending), return_when=FIRST_COMPLETED)
            for fut in done:
                job, attempt = pending.pop(fut)
                try:
                    value = fut.result()
                except FutureTimeout:
                    on_outcome(Outcome(job.key, "timeout", None, attempt, f"stopped after {timeout:g} s (run timeout)",
                                       float(timeout)))
                    continue
                except (ProcessExpired, BrokenProcessPool) as exc:
                    why = (f"worker died (exit code {exc.exitcode})" if isinstance(exc, ProcessExpired)
                           else "every worker of the pool died")
                    if attempt <= retries:
                        start(job, attempt + 1)
                    else:
                        on_outcome(Outcome(job.key, "crashed", None, attempt,
                                           f"{why} on each of {attempt} attempts"))
                    continue
                on_outcome(Outcome(job.key, "done", value, attempt))
    finally:
        for i, pool in enumerate(pools):
            if pending or i < len(pools) - 1:
                pool.stop()
            else:
                pool.close()
            pool.join()


def _run_dask(jobs, on_outcome, address, timeout):
    try:
        from distributed import Client, wait as dask_wait
        from distributed.scheduler import KilledWorker
    except ImportError:
        raise InputError("--dask needs dask.distributed: pip install -e '.[cluster]'") from None
    try:
        client = Client(address, timeout="10s")
    except (OSError, TimeoutError, ValueError) as exc:
        raise InputError(f"--dask {address}: no Dask scheduler there ({exc})") from None
    try:
        queue = list(jobs)[::-1]
        flight: dict = {}
        while queue or flight:
            slots = max(1, sum(client.nthreads().values()))
            while queue and len(flight) < slots:
                job = queue.pop()
                fut = client.submit(job.fn, *job.args, key=f"mcdpr-{job.key[:16]}-{uuid.uuid4().hex[:8]}",
                                    pure=False, retries=0)
                flight[fut] = (job, time.perf_counter())
            try:
                done = dask_wait(list(flight), timeout=_POLL_S, return_when="FIRST_COMPLETED").done
            except TimeoutError:
                done = set()
            for fut in done:
                job, t0 = flight.pop(fut)
                if fut.status == "finished":
                    on_outcome(Outcome(job.key, "done", fut.result(), 1, "", time.perf_counter() - t0))
                    continue
                exc = fut.exception()
                if isinstance(exc, KilledWorker):
                    on_outcome(Outcome(job.key, "crashed", None, 1, f"its workers died ({exc})",
                                       time.perf_counter() - t0))
                elif exc is not None:
                    raise exc
            if timeout is not None:
                now = time.perf_counter()
                late = [f for f, (_, t0) in flight.items() if now - t0 > timeout]
                if late:
                    _stop_late(client, late)
                for fut in late:
                    job, t0 = flight.pop(fut)
                    on_outcome(Outcome(job.key, "timeout", None, 1, f"stopped after {timeout:g} s (run timeout)",
                                       now - t0))
    finally:
        if flight:
            client.cancel(list(flight), force=True)
        client.close()


def _stop_late(client, futures: Iterable) -> None:
    """Cancel ``futures`` and restart the workers running them (a thread cannot be stopped)."""
    keys = {f.key for f in futures}
    workers = [w for w, ks in client.processing().items() if keys & set(ks)]
    client.cancel(list(futures), force=True)
    if workers:
        try:
            client.restart_workers(workers, raise_for_error=False)
        except Exception:  # noqa: BLE001 — no nanny: the job's thread runs on, its result is ignored
            pass

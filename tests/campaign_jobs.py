"""Job functions for tests/test_campaign.py, importable by spawned worker processes."""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path


def square(x):
    return x * x


def sleep_then(x, seconds):
    time.sleep(seconds)
    return x


def die():
    """Kill the process running this job (a crash the pool must survive)."""
    os.kill(os.getpid(), signal.SIGKILL)


def die_once(marker: str, x):
    """Kill this process the first time (no marker file yet); return ``x`` on a later attempt."""
    m = Path(marker)
    if not m.exists():
        m.write_text(str(os.getpid()))
        os.kill(os.getpid(), signal.SIGKILL)
    return x

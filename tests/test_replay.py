"""`mcdpr replay --web` with the real rerun viewer: a killed replay takes its server with it, and a busy
port is refused up front (exit 2) instead of the viewer failing with "Address already in use"."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from mcdpr_ompl.recording import viewer_executable

ROOT = Path(__file__).resolve().parents[1]


def test_the_viewer_is_installed():
    assert viewer_executable() is not None        # rerun-sdk ships it; the tests below need it


def _free_port_pair() -> int:
    for _ in range(50):
        with socket.socket() as a:
            a.bind(("127.0.0.1", 0))
            port = a.getsockname()[1]
        if port < 65000 and _free(port) and _free(port + 1):
            return port
    raise RuntimeError("no free pair of ports")


def _free(port: int) -> bool:
    with socket.socket() as s:
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            return False
    return True


@pytest.fixture(scope="module")
def rrd(tmp_path_factory) -> Path:
    from mcdpr_ompl import PlanOptions, load_scene, plan_scene
    from mcdpr_ompl.recording import write_recording
    out = tmp_path_factory.mktemp("rrd") / "open.rrd"
    write_recording(out, plan_scene(load_scene(ROOT / "scenes" / "open_floor.toml"), PlanOptions(timings=False)),
                    include_search=False)
    return out


def _start(rrd: Path, port: int) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "mcdpr_ompl.cli", "replay", str(rrd), "--web", "--port", str(port)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)


def _wait_listening(port: int, proc: subprocess.Popen, timeout: float = 30.0) -> None:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if proc.poll() is not None:
            raise AssertionError(f"replay ended early: {proc.stderr.read()}")
        if not _free(port + 1) and not _free(port):
            return
        time.sleep(0.2)
    raise AssertionError("the web viewer never listened")


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_a_killed_replay_stops_its_viewer(rrd, sig):
    port = _free_port_pair()
    proc = _start(rrd, port)
    try:
        _wait_listening(port, proc)
        proc.send_signal(sig)
        assert proc.wait(timeout=20) == 0
        t0 = time.monotonic()
        while not (_free(port) and _free(port + 1)) and time.monotonic() - t0 < 10:
            time.sleep(0.2)
        assert _free(port) and _free(port + 1), "the rerun server outlived the replay"
    finally:
        if proc.poll() is None:
            os.kill(proc.pid, signal.SIGKILL)
            proc.wait()


@pytest.mark.parametrize("busy", [0, 1])
def test_a_busy_port_is_refused_up_front(rrd, busy):
    port = _free_port_pair()
    with socket.socket() as s:
        s.bind(("127.0.0.1", port + busy))
        s.listen()
        r = subprocess.run([sys.executable, "-m", "mcdpr_ompl.cli", "replay", str(rrd), "--web", "--port", str(port)],
                           capture_output=True, text=True, timeout=60, cwd=ROOT)
    assert r.returncode == 2
    assert f"port {port + busy} is busy" in r.stderr and "--port" in r.stderr
    assert "Serving" not in r.stdout

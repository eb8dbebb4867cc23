"""``pignav-demo serve`` as a user runs it: the printed URL is the bound one, exposure warns, mistakes explain."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time

import pytest

pytest.importorskip("viser")

CMD = [sys.executable, "-m", "pignav_demo.cli", "serve"]


def _start(*args: str):
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    return subprocess.Popen([*CMD, *args], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env)


def _read_until(proc, needle: str, timeout: float = 60.0) -> str:
    seen = []
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        line = proc.stdout.readline()
        if not line:
            if proc.poll() is not None:
                break
            continue
        seen.append(line)
        if needle in line:
            return "".join(seen)
    raise AssertionError(f"{needle!r} not printed; output:\n{''.join(seen)}")


def _stop(proc) -> str:
    proc.send_signal(signal.SIGINT)
    try:
        rest, _ = proc.communicate(timeout=20)
    except subprocess.TimeoutExpired:
        proc.kill()
        rest, _ = proc.communicate()
    return rest


def test_busy_port_moves_and_prints_the_real_url():
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        proc = _start("--model", "oracle", "--port", str(port))
        try:
            out = _read_until(proc, "ready in")
        finally:
            rest = _stop(proc)
    assert f"port {port} is busy" in out
    url_line = next(line for line in out.splitlines() if "ready in" in line)
    real = int(url_line.rsplit(":", 1)[1].strip().rstrip("/"))
    assert real != port
    assert "bound to 127.0.0.1" in url_line and "WARNING" not in out
    assert "Traceback" not in out + rest
    assert proc.returncode == 0


def test_exposed_host_warns():
    proc = _start("--model", "oracle", "--host", "0.0.0.0", "--port", "0")
    try:
        out = _read_until(proc, "ready in")
    finally:
        _stop(proc)
    assert "WARNING: bound to 0.0.0.0" in out


@pytest.mark.parametrize("args, message", [
    (["--model", "nope"], "choose one of:"),
    (["--scene", "-1"], "non-negative integer"),
    (["--scene", "x"], "invalid int value"),
])
def test_user_mistakes_exit_2_with_a_message(args, message):
    res = subprocess.run([*CMD, *args], capture_output=True, text=True, timeout=60)
    assert res.returncode == 2
    assert message in res.stderr
    assert "Traceback" not in res.stderr

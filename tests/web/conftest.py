"""Fixtures for the web demo's tests: an in-process demo server on an ephemeral port, and websocket clients."""

from __future__ import annotations

import pytest

pytest.importorskip("viser")
pytest.importorskip("pybullet")

from webdemo_helpers import ViserTestClient  # noqa: E402


@pytest.fixture(scope="module")
def demo_server():
    """The demo on an ephemeral port with the A* expert driving (no trained checkpoint needed)."""
    from pignav_demo.serve import DemoServer

    demo = DemoServer(model="oracle", scene=0, host="127.0.0.1", port=0)
    try:
        yield demo
    finally:
        demo.close()


@pytest.fixture
def connect(demo_server):
    clients: list[ViserTestClient] = []

    def _connect() -> ViserTestClient:
        c = ViserTestClient(demo_server.port)
        clients.append(c)
        return c

    yield _connect
    for c in clients:
        c.close()

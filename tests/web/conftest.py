"""Fixtures for the web demo's tests: an in-process demo server on an ephemeral port, a minimal viser
websocket client that speaks the browser's wire protocol, and click rays at known places of the apartment.

viser's protocol (viser/infra/_infra.py): the client connects with the subprotocol ``viser-v<version>``;
client -> server frames are msgpack dicts with a ``"type"`` key; server -> client frames are
``[8 bytes msgpack length][8 bytes zstd length][zstd(msgpack {"messages": [...]})][binary buffers]``.
The server counts a client as connected after its first ``ViewerCameraMessage``.
"""

from __future__ import annotations

import math
import threading
import time
from types import SimpleNamespace

import numpy as np
import pytest

pytest.importorskip("viser")
pytest.importorskip("pybullet")


class ViserTestClient:
    """A websocket client for a viser server that records what the page would show."""

    def __init__(self, port: int) -> None:
        import msgspec
        import viser
        import zstandard
        from websockets.sync.client import connect

        self._msgpack = msgspec.msgpack
        self._zstd = zstandard.ZstdDecompressor()
        self.ws = connect(f"ws://127.0.0.1:{port}", subprotocols=[f"viser-v{viser.__version__}"],
                          max_size=64 * 1024 * 1024, open_timeout=20)
        self.lock = threading.Lock()
        self.markdown: dict[str, str] = {}  # GUI markdown uuid -> current content
        self.node_positions: dict[str, list] = {}  # scene node name -> history of positions
        self.notifications: list[str] = []
        self.message_types: set[str] = set()
        self.closed = False
        self._thread = threading.Thread(target=self._recv_loop, daemon=True)
        self._thread.start()
        self.send({"type": "ViewerCameraMessage", "wxyz": (1.0, 0.0, 0.0, 0.0), "position": (0.0, 0.0, 10.0),
                   "fov": 1.3, "near": 0.01, "far": 1000.0, "image_height": 720, "image_width": 1280,
                   "look_at": (0.0, 0.0, 0.0), "up_direction": (0.0, 0.0, 1.0)})

    def send(self, message: dict) -> None:
        self.ws.send(self._msgpack.encode(message))

    def click(self, origin, direction) -> None:
        """What the browser sends when the user clicks the 3D view: the camera ray through the pixel."""
        self.send({"type": "ScenePointerMessage", "event_type": "click",
                   "ray_origin": tuple(float(v) for v in origin), "ray_direction": tuple(float(v) for v in direction),
                   "screen_pos": ((0.5, 0.5),), "modifier": None})

    def _recv_loop(self) -> None:
        from websockets.exceptions import ConnectionClosed

        try:
            while True:
                data = self.ws.recv()
                n_inner = int.from_bytes(data[0:8], "little")
                n_comp = int.from_bytes(data[8:16], "little")
                inner = self._zstd.decompress(data[16:16 + n_comp], max_output_size=n_inner)
                for m in self._msgpack.decode(inner)["messages"]:
                    self._handle(m)
        except (ConnectionClosed, OSError):
            self.closed = True

    def _handle(self, m: dict) -> None:
        t = m["type"]
        with self.lock:
            self.message_types.add(t)
            if t == "GuiMarkdownMessage":
                self.markdown[m["uuid"]] = m["props"]["_markdown"]
            elif t == "GuiUpdateMessage" and "_markdown" in m["updates"]:
                self.markdown[m["uuid"]] = m["updates"]["_markdown"]
            elif t == "SetPositionMessage":
                self.node_positions.setdefault(m["name"], []).append(list(m["position"]))
            elif t == "NotificationShowMessage":
                self.notifications.append(f"{m['props'].get('title', '')}: {m['props'].get('body', '')}")

    def text(self) -> str:
        with self.lock:
            return "\n".join(self.markdown.values())

    def wait_for_text(self, needle: str, timeout: float = 30.0) -> str:
        t_end = time.monotonic() + timeout
        while time.monotonic() < t_end:
            txt = self.text()
            if needle in txt:
                return txt
            time.sleep(0.05)
        raise AssertionError(f"{needle!r} did not appear on the page within {timeout} s; page text:\n{self.text()}")

    def positions(self, name: str) -> list:
        with self.lock:
            return list(self.node_positions.get(name, []))

    def close(self) -> None:
        self.ws.close()
        self._thread.join(timeout=5)


def floor_goal_ray(demo, *, min_m: float = 2.0, max_m: float = 3.5, seed: int = 0):
    """A click ray (origin, direction) that looks down at a free floor point 2-3.5 m (path) from the robot,
    and that point; the ray comes from 6 m up, tilted so the goal faces +x."""
    from pignav_demo.serve_goal import GoalPick, goal_from_click

    sim = demo.sim
    rng = np.random.default_rng(seed)
    here = sim.world.pose[:2]
    for _ in range(500):
        xy = sim.planner.sample_free(rng)
        if not min_m <= sim.planner.geodesic_distance(here, xy) <= max_m:
            continue
        direction = np.array([0.3, 0.0, -1.0])
        origin = np.array([xy[0], xy[1], 0.0]) - 6.0 * direction
        if isinstance(goal_from_click(origin, direction, sim.world.scene.description, sim.planner.is_plannable),
                      GoalPick):
            return origin, direction, xy
    raise AssertionError("no clickable free floor point found")


def wall_ray(demo):
    """A click ray straight down onto the top of a wall."""
    wall = next(b for b in demo.world.scene.description.boxes if b.name == "wall" and max(b.size[:2]) > 2.0)
    x, y, _ = wall.center
    return np.array([x, y, 6.0]), np.array([0.0, 0.0, -1.0])


def dist(a, b) -> float:
    return math.hypot(a[0] - b[0], a[1] - b[1])


@pytest.fixture
def web():
    """The helpers above, for the test modules (pytest runs with --import-mode=importlib: no sibling imports)."""
    return SimpleNamespace(floor_goal_ray=floor_goal_ray, wall_ray=wall_ray, dist=dist, ViserTestClient=ViserTestClient)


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
    """Open websocket 'tabs' on the demo server (closed after the test)."""
    clients: list[ViserTestClient] = []

    def _connect() -> ViserTestClient:
        c = ViserTestClient(demo_server.port)
        clients.append(c)
        return c

    yield _connect
    for c in clients:
        c.close()

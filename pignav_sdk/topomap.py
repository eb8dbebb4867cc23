"""`TopoMap`: a graph of camera frames for long-range image-goal navigation.

Nodes are the frames of one or more tours (a route driven once, e.g. teleoperated), each with its
odometry pose when there is one. Edges are undirected and weighted by distance in metres:

* ``consecutive`` edges join frames that follow each other in a tour;
* ``closure`` edges join frames of different parts of the tours that the policy *and* the odometry
  agree are close (loop closures). A distance head alone links look-alike places all over a building,
  so a closure needs every available piece of evidence: both directions' predicted distance small,
  the two directions consistent with each other, the odometry consistent with the prediction, and the
  pair each other's best matches.

Scoring uses batched `Policy.step_batch` calls (``batch_size`` pairs per call), never one call per pair::

    topomap = TopoMap.build(frames, poses, policy=policy)       # frames: list of RGB images
    path, metres = topomap.shortest_path(0, 42)                 # Dijkstra
    topomap.save("maps/apartment")                              # frames/*.png + graph.json
    topomap = TopoMap.load("maps/apartment")

Poses are ``(x m, y m, yaw rad)`` in the tour's odometry frame (x forward, y left at the start,
yaw counter-clockwise; REP 103).
"""

from __future__ import annotations

import heapq
import json
import math
import os
from collections import deque
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from .errors import ConfigError, InvalidInputError, TopoMapError
from .preprocess import PreparedImages, load_images

FORMAT = "pignav-topomap"
FORMAT_VERSION = 1
EDGE_KINDS = ("consecutive", "closure")
IMAGE_FORMATS = ("png", "jpg")
GRAPH_FILE = "graph.json"
REJECTION_REASONS = ("odometry_prefilter", "distance", "asymmetry", "cycle", "odometry", "mutual")


@dataclass(frozen=True)
class Node:
    """One camera frame of a tour.

    Attributes:
        id: index of the node in the map, 0..N-1 (also the index of its image).
        tour: which tour the frame comes from (0, 1, ...).
        index: position of the frame within its tour (0, 1, ...).
        pose: ``(x m, y m, yaw rad)`` odometry of the frame, or ``None`` if the tour had none.
    """

    id: int
    tour: int
    index: int
    pose: tuple[float, float, float] | None = None


@dataclass(frozen=True)
class Edge:
    """An undirected edge between nodes `a` < `b`.

    Attributes:
        weight: metres to drive from one to the other (> 0).
        kind: ``"consecutive"`` (adjacent frames of a tour) or ``"closure"`` (a loop closure).
        evidence: why the edge exists: predicted distances both ways (``d_ab``, ``d_ba``, m), odometry
            distance and error (m), cycle error (m), mutual ranks... whatever was measured.
    """

    a: int
    b: int
    weight: float
    kind: str
    evidence: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class TopoMapBuildConfig:
    """How `TopoMap.build` decides edges. Metres throughout.

    Attributes:
        closure_distance: a closure needs the predicted distance to be at most this, in both directions.
        max_asymmetry: ... and the two directions to differ by at most this.
        max_cycle_error: ... and going a->b->a with the predicted relative poses to land within this
            of the start (``None`` skips the check; skipped too when the policy has no relative-pose head).
        min_separation: frames of one tour less than this apart along the tour are never closures
            (the tour's own consecutive edges already join them).
        odometry_tolerance: when poses are given, the odometric position of b seen from a must agree with
            the predicted relative position within this, plus `odometry_drift` per metre travelled
            between the two frames (odometry drifts with distance).
        odometry_drift: extra tolerance per metre of travel, metres per metre (0 for ground-truth poses).
        shared_pose_frame: True when all tours' poses are in one frame (a simulator, a SLAM map); False
            when each tour's odometry starts at its own origin, so poses of different tours are not
            compared (closures between tours then rest on the model's evidence alone).
        mutual_top_k: a closure (a, b) needs b among a's `k` best-scoring partners and a among b's.
        link_distance: with comparable poses, also join two frames the odometry puts at most this far
            apart (facing within `link_max_yaw` of each other) when the model predicts each within
            ``link_distance + odometry_tolerance`` (plus the drift allowance) of the other, in both
            directions: an *odometry link*, a closure edge whose ``evidence["rule"]`` is ``"odometry"``,
            weighted by the odometric distance. The odometry tells look-alikes apart, so links need no
            mutual-best-match; the model's check rejects pairs with a wall between them. Without links a
            map's routes follow the tour wherever no place was revisited facing the same way. ``None``
            (the default) builds none: a tour with drifting odometry should set it below the drift it
            can expect between revisits.
        link_max_yaw: the largest heading difference, radians, of an odometry link's two frames (views
            that share little are poor goals for each other).
        batch_size: pairs per `step_batch` call.
        min_edge_weight: lower bound of any edge weight, so that no edge is free.
    """

    closure_distance: float = 0.75
    max_asymmetry: float = 0.5
    max_cycle_error: float | None = 0.75
    min_separation: float = 2.0
    odometry_tolerance: float = 0.5
    odometry_drift: float = 0.02
    shared_pose_frame: bool = True
    mutual_top_k: int = 2
    link_distance: float | None = None
    link_max_yaw: float = math.pi / 2
    batch_size: int = 64
    min_edge_weight: float = 0.05

    def __post_init__(self) -> None:
        for name in ("closure_distance", "max_asymmetry", "min_edge_weight", "odometry_tolerance"):
            value = getattr(self, name)
            if not (_is_number(value) and value > 0):
                raise ConfigError(f"{name} must be a number > 0 metres, got {value!r}")
        for name in ("min_separation", "odometry_drift"):
            value = getattr(self, name)
            if not (_is_number(value) and value >= 0):
                raise ConfigError(f"{name} must be a number >= 0, got {value!r}")
        if self.link_distance is not None and not (_is_number(self.link_distance) and self.link_distance > 0):
            raise ConfigError(f"link_distance must be None or a number > 0 metres, got {self.link_distance!r}")
        if not (_is_number(self.link_max_yaw) and 0 <= self.link_max_yaw <= math.pi):
            raise ConfigError(f"link_max_yaw must be a number of radians in [0, pi], got {self.link_max_yaw!r}")
        if self.max_cycle_error is not None and not (_is_number(self.max_cycle_error) and self.max_cycle_error > 0):
            raise ConfigError(f"max_cycle_error must be None or a number > 0 metres, got {self.max_cycle_error!r}")
        for name in ("mutual_top_k", "batch_size"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ConfigError(f"{name} must be an integer >= 1, got {value!r}")
        if not isinstance(self.shared_pose_frame, bool):
            raise ConfigError(f"shared_pose_frame must be True or False, got {self.shared_pose_frame!r}")


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def _as_uint8_frames(images: Any, name: str, color_order: str = "rgb") -> list[np.ndarray]:
    """Any accepted image batch -> list of contiguous RGB uint8 H x W x 3 arrays (copies)."""
    arrays, batched = load_images(images, name=name, color_order=color_order)
    if not batched:
        raise InvalidInputError(
            f"{name}: expected a sequence of frames (a list of images or a B x H x W x 3 array), got a single "
            "image; pass [image] for a one-frame map"
        )
    out = []
    for a in arrays:
        if a.dtype != np.uint8:
            a = np.round(a * 255.0).astype(np.uint8)
        out.append(np.ascontiguousarray(a).copy())
    return out


def _as_poses(poses: Any, n: int) -> np.ndarray:
    try:
        arr = np.asarray(poses, dtype=np.float64)
    except (TypeError, ValueError):
        raise InvalidInputError(
            f"poses must be an N x 3 array of (x m, y m, yaw rad), got {type(poses).__name__}"
        ) from None
    if arr.shape != (n, 3):
        raise InvalidInputError(
            f"poses must have shape ({n}, 3) -- one (x m, y m, yaw rad) per frame -- got shape {arr.shape}"
        )
    if not np.isfinite(arr).all():
        raise InvalidInputError("poses contain NaN or Inf; pass poses=None for tours without odometry")
    return arr


def _as_tours(tours: Any, n: int) -> np.ndarray:
    if tours is None:
        return np.zeros(n, dtype=np.int64)
    arr = np.asarray(tours)
    if arr.shape != (n,) or not np.issubdtype(arr.dtype, np.integer) or (arr < 0).any():
        raise InvalidInputError(
            f"tours must be one integer tour id >= 0 per frame (shape ({n},)), got {arr.dtype} of shape {arr.shape}; "
            "frames of one tour must be listed in driving order"
        )
    return arr.astype(np.int64)


def _relative_xy(poses: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(P, 2): position of pose b[k] in the robot frame of pose a[k]."""
    d = poses[b, :2] - poses[a, :2]
    c, s = np.cos(poses[a, 2]), np.sin(poses[a, 2])
    return np.stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]], axis=1)


def _cycle_error(rel_ab: np.ndarray, rel_ba: np.ndarray) -> np.ndarray:
    """|translation of T_ab o T_ba|: how far from a one lands going a -> b -> a with predicted poses."""
    c, s = np.cos(rel_ab[:, 2]), np.sin(rel_ab[:, 2])
    x = rel_ab[:, 0] + c * rel_ba[:, 0] - s * rel_ba[:, 1]
    y = rel_ab[:, 1] + s * rel_ba[:, 0] + c * rel_ba[:, 1]
    return np.hypot(x, y)


def model_inputs(policy: Any, frames: Sequence[Any]) -> PreparedImages | list[Any]:
    """Frames as `take` indexes them: preprocessed once (`Policy.prepare`, N x 3 x S x S float32 in memory)
    when the policy can, else the frames themselves (any object with ``step_batch``)."""
    return policy.prepare(list(frames)) if callable(getattr(policy, "prepare", None)) else list(frames)


def take(inputs: PreparedImages | Sequence[Any], idx: Sequence[int]) -> PreparedImages | list[Any]:
    """The images ``idx`` of `model_inputs`' result, as one ``step_batch`` argument."""
    if isinstance(inputs, PreparedImages):
        return inputs[np.asarray(idx, dtype=np.int64)]
    return [inputs[int(i)] for i in idx]


def score_pairs(
    policy: Any, images: Sequence[np.ndarray] | PreparedImages, src: np.ndarray, dst: np.ndarray,
    batch_size: int = 64,
) -> tuple[np.ndarray, np.ndarray | None, int]:
    """Predict from image ``src[k]`` (observation) to image ``dst[k]`` (goal) for every k, in batches.

    ``images`` are frames, or `model_inputs` of them (preprocessed once, for several calls on one map).

    Returns ``(distance (P,) metres, relative_pose (P, 3) [x m, y m, yaw rad] in the src frame or None
    if the policy has no relative-pose head, number of step_batch calls)``.
    """
    src, dst = np.asarray(src, dtype=np.int64), np.asarray(dst, dtype=np.int64)
    P = len(src)
    dist = np.zeros(P, dtype=np.float64)
    rel: np.ndarray | None = np.zeros((P, 3), dtype=np.float64)
    calls = 0
    inputs = images if isinstance(images, PreparedImages) or not P else model_inputs(policy, images)
    for s in range(0, P, batch_size):
        a, b = src[s : s + batch_size], dst[s : s + batch_size]
        out = policy.step_batch(take(inputs, a), take(inputs, b))
        calls += 1
        if out.distance is None:
            raise TopoMapError(
                "the policy has no distance head (its checkpoint was trained with heads.distance off); "
                "topological maps weigh edges and localise with it: use a checkpoint with the distance head"
            )
        d = np.asarray(out.distance, dtype=np.float64).reshape(-1)
        if d.shape != (len(a),):
            raise TopoMapError(f"policy.step_batch returned {d.shape[0]} distances for a batch of {len(a)} pairs")
        dist[s : s + len(a)] = d
        if out.relative_pose is None or rel is None:
            rel = None
        else:
            rel[s : s + len(a)] = np.asarray(out.relative_pose, dtype=np.float64).reshape(len(a), 3)
    return dist, rel, calls


def select_keyframes(
    poses: Any, *, min_distance: float = 0.5, min_rotation: float = math.radians(30), tours: Any = None
) -> np.ndarray:
    """Indices of the frames to keep as map nodes: a frame is kept when the robot has moved at least
    `min_distance` metres or turned at least `min_rotation` radians since the last kept frame of its tour.
    The first and last frame of every tour are always kept.

    Args:
        poses: (T, 3) ``(x m, y m, yaw rad)`` odometry of every recorded frame, in driving order.
        tours: (T,) tour id of every frame, or None for one tour.
    """
    if not (_is_number(min_distance) and min_distance >= 0 and _is_number(min_rotation) and min_rotation >= 0):
        raise ConfigError(f"min_distance and min_rotation must be >= 0, got {min_distance!r}, {min_rotation!r}")
    arr = np.asarray(poses, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != 3 or len(arr) == 0:
        raise InvalidInputError(f"poses must be a non-empty T x 3 array of (x m, y m, yaw rad), got shape {arr.shape}")
    tour_ids = _as_tours(tours, len(arr))
    keep: list[int] = []
    last = -1
    for i in range(len(arr)):
        new_tour = i == 0 or tour_ids[i] != tour_ids[i - 1]
        end_of_tour = i == len(arr) - 1 or tour_ids[i + 1] != tour_ids[i]
        if new_tour:
            keep.append(i)
            last = i
            continue
        moved = math.hypot(*(arr[i, :2] - arr[last, :2]))
        turned = abs(math.remainder(arr[i, 2] - arr[last, 2], math.tau))
        if moved >= min_distance or turned >= min_rotation or end_of_tour:
            keep.append(i)
            last = i
    return np.asarray(keep, dtype=np.int64)


class TopoMap:
    """A graph of camera frames: nodes are images (with tour, index and optional pose), edges are metres.

    Build one from tours with `TopoMap.build`, or from explicit nodes and edges with the constructor.
    The map is immutable once built; planners take blocked edges as an argument instead.

    Args:
        images: one RGB image per node (stored as uint8 H x W x 3 copies).
        nodes: `Node` objects with ids 0..N-1 in order.
        edges: `Edge` objects; at most one edge per pair of nodes.
        info: free-form build record (configuration, counts, rejections), saved in the JSON.
    """

    def __init__(
        self,
        images: Sequence[Any],
        nodes: Sequence[Node],
        edges: Iterable[Edge],
        *,
        info: dict[str, Any] | None = None,
    ) -> None:
        frames = _as_uint8_frames(list(images), "images") if len(images) else []
        nodes = tuple(nodes)
        if len(frames) != len(nodes) or not nodes:
            raise TopoMapError(
                f"a map needs one image per node and at least one node, got {len(frames)} images and {len(nodes)} nodes"
            )
        for i, n in enumerate(nodes):
            if not isinstance(n, Node) or n.id != i:
                raise TopoMapError(f"nodes must be Node objects with ids 0..N-1 in order; entry {i} is {n!r}")
        edges = tuple(edges)
        self._adj: list[list[tuple[int, float, int]]] = [[] for _ in nodes]
        self._edge_index: dict[tuple[int, int], int] = {}
        for k, e in enumerate(edges):
            if not isinstance(e, Edge):
                raise TopoMapError(f"edges must be Edge objects; entry {k} is {type(e).__name__}")
            if not (0 <= e.a < e.b < len(nodes)):
                raise TopoMapError(f"edge {k} joins nodes ({e.a}, {e.b}); expected 0 <= a < b < {len(nodes)}")
            if e.kind not in EDGE_KINDS:
                raise TopoMapError(f"edge {k} has kind {e.kind!r}; expected one of {EDGE_KINDS}")
            if not (_is_number(e.weight) and e.weight > 0):
                raise TopoMapError(f"edge {k} ({e.a}-{e.b}) has weight {e.weight!r}; weights are metres > 0")
            if (e.a, e.b) in self._edge_index:
                raise TopoMapError(f"edge {k} duplicates an earlier edge between nodes {e.a} and {e.b}")
            self._edge_index[(e.a, e.b)] = k
            self._adj[e.a].append((e.b, float(e.weight), k))
            self._adj[e.b].append((e.a, float(e.weight), k))
        self._images = tuple(frames)
        self._nodes = nodes
        self._edges = edges
        self.info: dict[str, Any] = dict(info or {})

    # -- building -------------------------------------------------------------------------------

    @classmethod
    def build(
        cls,
        images: Any,
        poses: Any = None,
        *,
        policy: Any,
        tours: Any = None,
        config: TopoMapBuildConfig | None = None,
        color_order: str = "rgb",
    ) -> TopoMap:
        """Build a map from the frames of one or more tours.

        Args:
            images: N frames in driving order (a list of images or an N x H x W x 3 array; any form
                `Policy.step` accepts).
            poses: (N, 3) ``(x m, y m, yaw rad)`` odometry per frame, or None. With poses, consecutive
                edges weigh the odometric step length and closures must agree with the odometry; without,
                weights are the model's distances and closures rest on the model's evidence alone.
            policy: a `Policy` (or any object with a compatible ``step_batch(obs, goals)``) whose outputs
                include the distance head (and, for the stricter checks, the relative-pose head).
            tours: (N,) integer tour id per frame (frames of one tour contiguous or not, in driving
                order), or None for a single tour.
            config: `TopoMapBuildConfig` thresholds.
            color_order: ``"bgr"`` for frames straight from OpenCV.

        The build record (counts of pairs scored, policy calls and of candidate pairs rejected by each
        check) is in ``topomap.info``.
        """
        cfg = config if config is not None else TopoMapBuildConfig()
        if not isinstance(cfg, TopoMapBuildConfig):
            raise ConfigError(f"config must be a TopoMapBuildConfig, got {type(cfg).__name__}")
        if not hasattr(policy, "step_batch"):
            raise InvalidInputError(
                f"policy must be a Policy (or have step_batch(obs, goals)), got {type(policy).__name__}"
            )
        frames = _as_uint8_frames(images, "images", color_order)
        N = len(frames)
        tour_ids = _as_tours(tours, N)
        P = _as_poses(poses, N) if poses is not None else None

        # Consecutive pairs: adjacent frames (in list order) of the same tour.
        order = {t: np.flatnonzero(tour_ids == t) for t in np.unique(tour_ids)}
        index_in_tour = np.zeros(N, dtype=np.int64)
        cons: list[tuple[int, int]] = []
        for idx in order.values():
            index_in_tour[idx] = np.arange(len(idx))
            cons.extend(zip(idx[:-1].tolist(), idx[1:].tolist(), strict=True))
        ca = np.array([a for a, _ in cons], dtype=np.int64)
        cb = np.array([b for _, b in cons], dtype=np.int64)
        inputs = model_inputs(policy, frames)  # each frame preprocessed once for both scoring passes
        d_cons, _, calls = score_pairs(
            policy, inputs, np.concatenate([ca, cb]), np.concatenate([cb, ca]), cfg.batch_size
        )
        d_ab_c, d_ba_c = d_cons[: len(ca)], d_cons[len(ca) :]
        if P is not None:
            step_len = np.hypot(*(P[cb, :2] - P[ca, :2]).T) if len(ca) else np.zeros(0)
        else:
            step_len = 0.5 * (d_ab_c + d_ba_c)
        weights_c = np.maximum(step_len, cfg.min_edge_weight)
        along = np.zeros(N)  # metres along the tour from its first frame
        for k in range(len(ca)):
            along[cb[k]] = along[ca[k]] + step_len[k]

        edges: list[Edge] = []
        for k in range(len(ca)):
            ev = {"d_ab": _r(d_ab_c[k]), "d_ba": _r(d_ba_c[k])}
            if P is not None:
                ev["odometry_distance"] = _r(step_len[k])
            a, b = sorted((int(ca[k]), int(cb[k])))
            edges.append(Edge(a, b, _r(weights_c[k]), "consecutive", ev))

        closures, report = _find_closures(policy, inputs, P, tour_ids, along, cfg)
        calls += report.pop("policy_calls")
        existing = {(e.a, e.b) for e in edges}
        edges.extend(e for e in closures if (e.a, e.b) not in existing)

        nodes = [
            Node(i, int(tour_ids[i]), int(index_in_tour[i]), None if P is None else tuple(float(v) for v in P[i]))
            for i in range(N)
        ]
        info = {
            "config": asdict(cfg),
            "num_nodes": N,
            "num_tours": len(order),
            "num_consecutive": len(ca),
            "num_closures": len(closures),
            "has_poses": P is not None,
            "policy_calls": calls,
            **report,
            "policy": repr(policy),
        }
        return cls(frames, nodes, edges, info=info)

    # -- the graph ------------------------------------------------------------------------------

    def __len__(self) -> int:
        return len(self._nodes)

    def __repr__(self) -> str:
        kinds = [e.kind for e in self._edges]
        return (
            f"TopoMap(nodes={len(self)}, consecutive={kinds.count('consecutive')}, "
            f"closures={kinds.count('closure')}, tours={len({n.tour for n in self._nodes})})"
        )

    @property
    def images(self) -> tuple[np.ndarray, ...]:
        """The node images, RGB uint8 H x W x 3, indexed by node id (do not modify them)."""
        return self._images

    @property
    def nodes(self) -> tuple[Node, ...]:
        return self._nodes

    @property
    def edges(self) -> tuple[Edge, ...]:
        return self._edges

    @property
    def poses(self) -> np.ndarray | None:
        """(N, 3) ``(x m, y m, yaw rad)`` of every node, or None unless every node has a pose."""
        if any(n.pose is None for n in self._nodes):
            return None
        return np.array([n.pose for n in self._nodes], dtype=np.float64)

    def edge(self, a: int, b: int) -> Edge | None:
        """The edge between nodes a and b (either order), or None."""
        k = self._edge_index.get((min(a, b), max(a, b)))
        return None if k is None else self._edges[k]

    def neighbors(self, node: int) -> list[tuple[int, float]]:
        """[(neighbour id, edge weight m), ...] of `node`."""
        self._check_node(node)
        return [(v, w) for v, w, _ in self._adj[node]]

    def within_hops(self, node: int, hops: int) -> list[int]:
        """Nodes at most `hops` edges from `node` (itself included), nearest first (breadth-first)."""
        self._check_node(node)
        seen = {node: 0}
        queue = deque([node])
        while queue:
            u = queue.popleft()
            if seen[u] == hops:
                continue
            for v, _, _ in self._adj[u]:
                if v not in seen:
                    seen[v] = seen[u] + 1
                    queue.append(v)
        return list(seen)

    def within_distance(self, node: int, radius: float) -> list[int]:
        """Nodes at most `radius` metres from `node` along the map (itself included), nearest first."""
        self._check_node(node)
        if not (_is_number(radius) and radius >= 0):
            raise InvalidInputError(f"radius must be a number >= 0 metres, got {radius!r}")
        dist = {node: 0.0}
        done: list[int] = []
        finished: set[int] = set()
        heap = [(0.0, node)]
        while heap:
            d, u = heapq.heappop(heap)
            if u in finished:
                continue
            finished.add(u)
            done.append(u)
            for v, w, _ in self._adj[u]:
                nd = d + w
                if nd <= radius and nd < dist.get(v, math.inf):
                    dist[v] = nd
                    heapq.heappush(heap, (nd, v))
        return done

    def dijkstra(self, source: int, *, blocked: Iterable[tuple[int, int]] = ()) -> tuple[np.ndarray, np.ndarray]:
        """Shortest distances from `source` to every node (the graph is undirected).

        Args:
            blocked: node pairs whose edge must not be used.

        Returns:
            ``(dist, prev)``: dist (N,) float64 metres (``inf`` where unreachable) and prev (N,) int64, the
            node before each node on its shortest path from `source` (-1 for the source and unreachable nodes).
        """
        dist, prev, _ = self.routes_to(source, blocked=blocked)  # undirected: routes to = paths from
        return dist, prev

    def routes_to(
        self, target: int, *, blocked: Iterable[tuple[int, int]] = (), reverse_penalty: float = 1.0
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Every node's cheapest route to `target`, where a hop whose target image faces away from the direction
        of travel costs `reverse_penalty` times its weight (an image-goal policy turns round to match such an
        image). With poses, a hop u -> v faces away when v's heading is more than 90 degrees from the
        direction from u to v (hops shorter than 0.1 m never do); without, when it drives a consecutive edge
        against its tour (from a later frame to an earlier one).

        Returns:
            ``(cost, next_hop, metres)``: (N,) route cost (metres, the reversed hops weighted), (N,) int64
            next node toward `target` (-1 at the target and where unreachable), (N,) metres along the route.
            ``reverse_penalty=1`` is plain Dijkstra on the undirected graph.
        """
        self._check_node(target)
        if not (_is_number(reverse_penalty) and reverse_penalty >= 1):
            raise InvalidInputError(f"reverse_penalty must be a number >= 1, got {reverse_penalty!r}")
        skip = {
            self._edge_index[(min(a, b), max(a, b))] for a, b in blocked if (min(a, b), max(a, b)) in self._edge_index
        }
        n = len(self)
        cost, metres = [math.inf] * n, [math.inf] * n
        nxt = [-1] * n
        done = [False] * n
        cost[target] = metres[target] = 0.0
        heap = [(0.0, target)]
        while heap:
            d, v = heapq.heappop(heap)
            if done[v]:
                continue
            done[v] = True
            for u, w, k in self._adj[v]:  # the hop u -> v
                if k in skip:
                    continue
                nd = d + w * (reverse_penalty if reverse_penalty != 1 and self._faces_away(u, v, k) else 1.0)
                if nd < cost[u]:
                    cost[u], nxt[u], metres[u] = nd, v, metres[v] + w
                    heapq.heappush(heap, (nd, u))
        return np.array(cost, dtype=np.float64), np.array(nxt, dtype=np.int64), np.array(metres, dtype=np.float64)

    def hop_faces_away(self, a: int, b: int) -> bool:
        """Does driving from node `a` to its neighbour `b` head toward an image that faces away from the direction
        of travel (the rule of `routes_to`' `reverse_penalty`)?"""
        k = self._edge_index.get((min(a, b), max(a, b)))
        if k is None:
            raise TopoMapError(f"nodes {a} and {b} are not joined by an edge")
        return self._faces_away(a, b, k)

    def _faces_away(self, u: int, v: int, k: int) -> bool:
        """Does the hop u -> v (edge k) drive toward an image that faces away from the direction of travel?"""
        a, b = self._nodes[u], self._nodes[v]
        if a.pose is not None and b.pose is not None:
            dx, dy = b.pose[0] - a.pose[0], b.pose[1] - a.pose[1]
            if math.hypot(dx, dy) < 0.1:
                return False
            return math.cos(b.pose[2]) * dx + math.sin(b.pose[2]) * dy < 0
        return self._edges[k].kind == "consecutive" and a.tour == b.tour and a.index > b.index

    def shortest_path(
        self, start: int, goal: int, *, blocked: Iterable[tuple[int, int]] = ()
    ) -> tuple[list[int], float]:
        """Dijkstra's shortest path: ``([start, ..., goal], length in metres)``.

        Raises `TopoMapError` when no path joins the two nodes.
        """
        self._check_node(goal)
        blocked = list(blocked)
        dist, prev = self.dijkstra(start, blocked=blocked)
        if not math.isfinite(dist[goal]):
            raise TopoMapError(
                f"no path from node {start} to node {goal}: the map has {len(self.components(blocked=blocked))} "
                "disconnected parts; drive a tour that joins them, or relax the closure thresholds"
            )
        path = [goal]
        while path[-1] != start:
            path.append(int(prev[path[-1]]))
        return path[::-1], float(dist[goal])

    def path_length(self, path: Sequence[int]) -> float:
        """Sum of the edge weights along `path` (metres); raises `TopoMapError` if two nodes are not joined."""
        total = 0.0
        for a, b in zip(path[:-1], path[1:], strict=True):
            e = self.edge(a, b)
            if e is None:
                raise TopoMapError(f"nodes {a} and {b} are not joined by an edge")
            total += e.weight
        return total

    def components(self, *, blocked: Iterable[tuple[int, int]] = ()) -> list[list[int]]:
        """Connected components (lists of node ids), largest first."""
        blocked = list(blocked)
        left = set(range(len(self)))
        parts = []
        while left:
            dist, _ = self.dijkstra(min(left), blocked=blocked)
            part = [int(i) for i in np.flatnonzero(np.isfinite(dist))]
            parts.append(part)
            left -= set(part)
        return sorted(parts, key=len, reverse=True)

    def _check_node(self, node: Any) -> None:
        if isinstance(node, bool) or not isinstance(node, int | np.integer) or not 0 <= node < len(self):
            raise InvalidInputError(f"node must be an integer id in [0, {len(self) - 1}], got {node!r}")

    # -- files ----------------------------------------------------------------------------------

    def to_dict(self) -> dict[str, Any]:
        """The graph as JSON-able data (what ``graph.json`` holds, without the image files' names)."""
        return {
            "format": FORMAT,
            "version": FORMAT_VERSION,
            "frame": "poses are (x m, y m, yaw rad) odometry, x forward, y left, yaw counter-clockwise",
            "units": "edge weights and distances in metres",
            "nodes": [
                {"id": n.id, "tour": n.tour, "index": n.index, "pose": None if n.pose is None else list(n.pose)}
                for n in self._nodes
            ],
            "edges": [
                {"a": e.a, "b": e.b, "kind": e.kind, "weight": e.weight, "evidence": e.evidence} for e in self._edges
            ],
            "build": self.info,
        }

    def save(
        self,
        directory: str | os.PathLike,
        *,
        image_format: str = "png",
        jpeg_quality: int = 95,
        overwrite: bool = False,
    ) -> Path:
        """Write ``frames/000000.png ...`` (RGB frames) and ``graph.json`` (nodes, edges, evidence) to `directory`.

        ``image_format="jpg"`` makes smaller files; it is lossy, so loaded images then differ slightly.
        """
        if image_format not in IMAGE_FORMATS:
            raise ConfigError(f"image_format must be one of {IMAGE_FORMATS}, got {image_format!r}")
        root = Path(directory)
        if (root / GRAPH_FILE).exists() and not overwrite:
            raise TopoMapError(f"{root / GRAPH_FILE} exists; pass overwrite=True to replace the map there")
        (root / "frames").mkdir(parents=True, exist_ok=True)
        data = self.to_dict()
        params = [cv2.IMWRITE_JPEG_QUALITY, int(jpeg_quality)] if image_format == "jpg" else []
        for node, img in zip(data["nodes"], self._images, strict=True):
            rel = f"frames/{node['id']:06d}.{image_format}"
            if not cv2.imwrite(str(root / rel), cv2.cvtColor(img, cv2.COLOR_RGB2BGR), params):
                raise TopoMapError(f"could not write {root / rel}")
            node["image"] = rel
        tmp = root / (GRAPH_FILE + ".tmp")
        tmp.write_text(json.dumps(data, indent=1) + "\n")
        os.replace(tmp, root / GRAPH_FILE)
        return root

    @classmethod
    def load(cls, directory: str | os.PathLike) -> TopoMap:
        """Read a map written by `save`."""
        root = Path(directory)
        path = root / GRAPH_FILE
        if not path.is_file():
            raise TopoMapError(f"no {GRAPH_FILE} in {root}; expected a directory written by TopoMap.save")
        try:
            data = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise TopoMapError(f"{path} is not readable JSON: {exc}") from None
        if not isinstance(data, dict) or data.get("format") != FORMAT:
            raise TopoMapError(
                f"{path} is not a {FORMAT} file (format field {data.get('format')!r})"
                if isinstance(data, dict)
                else f"{path} is not a {FORMAT} file"
            )
        if data.get("version") != FORMAT_VERSION:
            raise TopoMapError(
                f"{path} has format version {data.get('version')!r}; this SDK reads version "
                f"{FORMAT_VERSION}: upgrade pignav-sdk or rebuild the map"
            )
        try:
            nodes, images = [], []
            for n in data["nodes"]:
                img_path = root / n["image"]
                bgr = cv2.imread(str(img_path), cv2.IMREAD_COLOR)
                if bgr is None:
                    raise TopoMapError(f"node {n['id']}: cannot read its image {img_path}")
                images.append(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))
                pose = None if n["pose"] is None else tuple(float(v) for v in n["pose"])
                nodes.append(Node(int(n["id"]), int(n["tour"]), int(n["index"]), pose))
            edges = [
                Edge(int(e["a"]), int(e["b"]), float(e["weight"]), str(e["kind"]), dict(e.get("evidence", {})))
                for e in data["edges"]
            ]
        except (KeyError, TypeError, ValueError) as exc:
            raise TopoMapError(
                f"{path} is malformed ({type(exc).__name__}: {exc}); rebuild or re-save the map"
            ) from None
        return cls(images, nodes, edges, info=data.get("build"))


def _r(x: float) -> float:
    """Round to 0.1 mm: keeps graph.json readable and makes save/load exact."""
    return round(float(x), 4)


def _find_closures(
    policy: Any,
    frames: PreparedImages | list[np.ndarray],
    P: np.ndarray | None,
    tour_ids: np.ndarray,
    along: np.ndarray,
    cfg: TopoMapBuildConfig,
) -> tuple[list[Edge], dict[str, Any]]:
    """Loop-closure edges and a report of how many candidate pairs each check rejected."""
    N = len(frames)
    rejected = dict.fromkeys(REJECTION_REASONS, 0)
    ia, ib = np.triu_indices(N, k=1)
    same = tour_ids[ia] == tour_ids[ib]
    keep = ~same | (np.abs(along[ia] - along[ib]) >= cfg.min_separation)
    ia, ib, same = ia[keep], ib[keep], same[keep]
    considered = len(ia)
    # Odometry is comparable within a tour, and across tours when they share a frame.
    comparable = np.ones(len(ia), bool) if (P is not None and cfg.shared_pose_frame) else same.copy()
    if P is None:
        comparable[:] = False
    travelled = np.where(same, np.abs(along[ia] - along[ib]), along[ia] + along[ib])
    tol = cfg.odometry_tolerance + cfg.odometry_drift * travelled
    if P is not None:
        odom_dist = np.hypot(*(P[ib, :2] - P[ia, :2]).T)
        reach = max(cfg.closure_distance, cfg.link_distance or 0.0)
        near = ~comparable | (odom_dist <= reach + tol)
        rejected["odometry_prefilter"] = int((~near).sum())
        ia, ib, comparable, tol, odom_dist = ia[near], ib[near], comparable[near], tol[near], odom_dist[near]
    report: dict[str, Any] = {"closure_pairs_considered": considered, "closure_pairs_scored": len(ia)}
    if cfg.link_distance is not None:
        report["links"] = {"candidates": 0, "accepted": 0, "rejected_by_model": 0}
    if len(ia) == 0:
        return [], {**report, "rejected": rejected, "policy_calls": 0}

    d, rel, calls = score_pairs(policy, frames, np.concatenate([ia, ib]), np.concatenate([ib, ia]), cfg.batch_size)
    M = len(ia)
    d_ab, d_ba = d[:M], d[M:]
    ok = (d_ab <= cfg.closure_distance) & (d_ba <= cfg.closure_distance)
    rejected["distance"] = int((~ok).sum())
    asym = np.abs(d_ab - d_ba)
    bad = ok & (asym > cfg.max_asymmetry)
    rejected["asymmetry"] = int(bad.sum())
    ok &= ~bad
    cyc = None
    if rel is not None and cfg.max_cycle_error is not None:
        cyc = _cycle_error(rel[:M], rel[M:])
        bad = ok & (cyc > cfg.max_cycle_error)
        rejected["cycle"] = int(bad.sum())
        ok &= ~bad
    odom_err = np.full(M, np.nan)
    if P is not None:
        if rel is not None:  # predicted relative position vs odometric, in both directions
            err_ab = np.hypot(*(rel[:M, :2] - _relative_xy(P, ia, ib)).T)
            err_ba = np.hypot(*(rel[M:, :2] - _relative_xy(P, ib, ia)).T)
            odom_err = np.maximum(err_ab, err_ba)
        else:  # distance only
            odom_err = np.abs(0.5 * (d_ab + d_ba) - odom_dist)
        bad = ok & comparable & (odom_err > tol)
        rejected["odometry"] = int(bad.sum())
        ok &= ~bad

    # Mutual agreement: each is among the other's k best partners.
    score = 0.5 * (d_ab + d_ba)
    cand = np.flatnonzero(ok)
    partners: dict[int, list[tuple[float, int]]] = {}
    for k in cand:
        partners.setdefault(int(ia[k]), []).append((score[k], k))
        partners.setdefault(int(ib[k]), []).append((score[k], k))
    rank: dict[tuple[int, int], int] = {}
    for node, lst in partners.items():
        for r, (_, k) in enumerate(sorted(lst)):
            rank[(node, int(k))] = r
    edges = []
    for k in cand:
        a, b = int(ia[k]), int(ib[k])
        ra, rb = rank[(a, int(k))], rank[(b, int(k))]
        if ra >= cfg.mutual_top_k or rb >= cfg.mutual_top_k:
            rejected["mutual"] += 1
            continue
        ev: dict[str, Any] = {"d_ab": _r(d_ab[k]), "d_ba": _r(d_ba[k]), "rank_a": ra, "rank_b": rb}
        if cyc is not None:
            ev["cycle_error"] = _r(cyc[k])
        if P is not None:
            ev["odometry_distance"] = _r(odom_dist[k])
            if comparable[k]:
                ev["odometry_error"] = _r(odom_err[k])
                ev["odometry_tolerance"] = _r(tol[k])
            else:
                ev["odometry"] = "not comparable (tours in different odometry frames)"
        if int(tour_ids[a]) != int(tour_ids[b]):
            ev["tours"] = [int(tour_ids[a]), int(tour_ids[b])]
        ev["rule"] = "model"
        edges.append(Edge(a, b, _r(max(score[k], cfg.min_edge_weight)), "closure", ev))
    if cfg.link_distance is not None and P is not None:
        links, report["links"] = _odometry_links(P, ia, ib, comparable, odom_dist, tol, d_ab, d_ba, cfg,
                                                 {(e.a, e.b) for e in edges})
        edges.extend(links)
    return edges, {**report, "rejected": rejected, "policy_calls": calls}


def _odometry_links(
    P: np.ndarray, ia: np.ndarray, ib: np.ndarray, comparable: np.ndarray, odom_dist: np.ndarray, tol: np.ndarray,
    d_ab: np.ndarray, d_ba: np.ndarray, cfg: TopoMapBuildConfig, taken: set[tuple[int, int]],
) -> tuple[list[Edge], dict[str, int]]:
    """Closure edges between frames the odometry puts within `link_distance` (facing within `link_max_yaw`)
    and the model predicts near, both ways: see `TopoMapBuildConfig.link_distance`."""
    dyaw = np.abs(np.remainder(P[ib, 2] - P[ia, 2] + math.pi, math.tau) - math.pi)
    cand = comparable & (odom_dist <= cfg.link_distance) & (dyaw <= cfg.link_max_yaw)
    cand &= np.array([(int(a), int(b)) not in taken for a, b in zip(ia, ib, strict=True)], dtype=bool)
    limit = cfg.link_distance + tol
    ok = cand & (d_ab <= limit) & (d_ba <= limit)
    edges = []
    for k in np.flatnonzero(ok):
        a, b = int(ia[k]), int(ib[k])
        ev = {"rule": "odometry", "d_ab": _r(d_ab[k]), "d_ba": _r(d_ba[k]), "odometry_distance": _r(odom_dist[k]),
              "yaw_difference": _r(dyaw[k]), "model_limit": _r(limit[k])}
        edges.append(Edge(a, b, _r(max(odom_dist[k], cfg.min_edge_weight)), "closure", ev))
    counts = {"candidates": int(cand.sum()), "accepted": int(ok.sum()), "rejected_by_model": int((cand & ~ok).sum())}
    return edges, counts

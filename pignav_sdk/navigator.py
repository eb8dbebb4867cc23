"""`TopoNavigator`: long-range image-goal navigation over a `TopoMap`, one policy step at a time.

Each step the navigator localises the robot in the graph (scores the observation against the map images
near its last node, with hysteresis; against all of them when lost), keeps a shortest path (Dijkstra) to
the node nearest the goal image, and asks the policy to drive toward a subgoal image a few nodes along
that path -- the goal image itself on the last stretch::

    nav = TopoNavigator(policy, topomap)
    nav.set_goal(goal_rgb)
    while True:
        out = nav.step(camera_rgb)              # a StepOutput (metres, robot frame) + out.state
        if out.state.reached:
            break
        base.send(*controller.command(out))

`step(obs, goal)` also takes the goal image directly (a new goal image triggers `set_goal`), so a
navigator can stand wherever a loop expects a `Policy`: ``policy.step(obs, goal_image)``.

Everything it decides is in `PlanState` (``out.state`` / ``nav.state``): the node it believes it is at,
the localisation scores, the path, the subgoal, why it replanned.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .errors import ConfigError, InvalidInputError, TopoMapError
from .policy import StepOutput, pad_history
from .preprocess import PreparedImages, load_images
from .topomap import TopoMap, model_inputs, take


@dataclass(frozen=True)
class NavigatorConfig:
    """How `TopoNavigator` localises and picks subgoals. Distances are metres (the policy's predictions).

    Attributes:
        window_hops: localisation scores the nodes at most this many edges from the last node.
        hysteresis: switch to another node only when its predicted distance is this much smaller than
            the current node's (a standing robot does not flicker between two nodes).
        lost_distance: when no node in the window is predicted closer than this, the robot is lost:
            search the whole map and relocalise without hysteresis.
        lookahead: the subgoal is this many nodes ahead along the path...
        max_subgoal_distance: ... but at most this far along the path (at least one node ahead).
        advance_distance: when the robot is predicted this close to the subgoal, take the next node.
        arrival_distance: arrival needs the predicted distance to the goal image below this...
        arrival_graph_distance: ... and the current node at most this far from the goal node along the map
            (so that a look-alike of the goal elsewhere in the building does not count).
        goal_consensus: `set_goal` puts the goal where at least this many map nodes close to each other
            (within `goal_consensus_radius` along the map) all predict it near: each node's support is the
            mean of the `goal_consensus` best scores in its neighbourhood, and the goal node is the best-scoring
            node of the best-supported neighbourhood. A look-alike fools the model at one node, rarely at its
            neighbours too. ``1``: the single best-scoring node.
        goal_consensus_radius: the neighbourhood of `goal_consensus`, metres along the map.
        goal_max_distance: `set_goal` raises `TopoMapError` when no node is predicted closer than this to
            the goal image (``None``: accept the best node whatever its score).
        direct_distance: when the goal image itself is predicted closer than this, drive toward it directly
            instead of through the plan's nodes (``0``, the default: only at the end of the plan). A goal
            localised to the wrong node is then still reached once the robot sees it near.
        direct_map_distance: ... but only while the map distance from the current node to the goal node is
            at most this (``None``: no such check). A model trained on goals a few metres ahead has never
            seen a far goal and may predict one near; the map says whether that can be true.
        symmetric: score each pair of images in both directions (observation -> node and node ->
            observation, one more batched call) and use the mean, for localising the robot and the goal.
            A look-alike rarely fools the model both ways (the loop-closure check uses the same idea).
        reverse_penalty: plans weigh a hop toward an image that faces away from the way the robot goes this
            many times its length (`TopoMap.routes_to`: with poses, the image's heading more than 90 degrees
            from the hop's direction; without, a consecutive edge driven against its tour): the policy would
            turn round to match it. Where a tour drove a stretch both ways the plan takes the frames that face
            the way it goes. ``1``: plain shortest paths.
        batch_size: images per `step_batch` call.
    """

    window_hops: int = 3
    hysteresis: float = 0.3
    lost_distance: float = 2.5
    lookahead: int = 2
    max_subgoal_distance: float = 3.0
    advance_distance: float = 0.4
    arrival_distance: float = 0.4
    arrival_graph_distance: float = 2.0
    goal_consensus: int = 2
    goal_consensus_radius: float = 1.5
    goal_max_distance: float | None = None
    direct_distance: float = 0.0
    direct_map_distance: float | None = None
    symmetric: bool = True
    reverse_penalty: float = 1.0
    batch_size: int = 64

    def __post_init__(self) -> None:
        for name in ("window_hops", "lookahead", "batch_size", "goal_consensus"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ConfigError(f"{name} must be an integer >= 1, got {value!r}")
        for name in ("lost_distance", "max_subgoal_distance", "arrival_distance", "goal_consensus_radius"):
            if not _positive(getattr(self, name)):
                raise ConfigError(f"{name} must be a number > 0 metres, got {getattr(self, name)!r}")
        for name in ("hysteresis", "advance_distance", "arrival_graph_distance", "direct_distance"):
            value = getattr(self, name)
            if not (_positive(value) or value == 0):
                raise ConfigError(f"{name} must be a number >= 0 metres, got {value!r}")
        if self.direct_map_distance is not None and not _positive(self.direct_map_distance):
            raise ConfigError(
                f"direct_map_distance must be None or a number > 0 metres, got {self.direct_map_distance!r}"
            )
        if not (_positive(self.reverse_penalty) and self.reverse_penalty >= 1):
            raise ConfigError(f"reverse_penalty must be a number >= 1, got {self.reverse_penalty!r}")
        if not isinstance(self.symmetric, bool):
            raise ConfigError(f"symmetric must be True or False, got {self.symmetric!r}")
        if self.goal_max_distance is not None and not _positive(self.goal_max_distance):
            raise ConfigError(f"goal_max_distance must be None or a number > 0 metres, got {self.goal_max_distance!r}")


def _positive(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value) and value > 0


@dataclass(frozen=True)
class PlanState:
    """What the navigator decided at one step (all distances metres, predicted by the policy unless noted).

    Attributes:
        step: steps since `set_goal` / `reset` (1 for the first).
        current_node: the map node the robot is localised at.
        subgoal_node: the node whose image the policy drove toward, or ``None`` when it drove toward the
            goal image itself (`target` is then ``"goal"``).
        goal_node: the node nearest the goal image.
        target: ``"node"`` or ``"goal"``.
        path: node ids from `current_node` to `goal_node` (the plan still to drive).
        nodes_left: ``len(path) - 1``.
        path_length: map distance along `path` (sum of edge weights).
        reached: the robot is at the goal (predicted distance to the goal image < ``arrival_distance``
            and the current node within ``arrival_graph_distance`` of the goal node).
        localisation: ``"window"`` (nodes near the last one) or ``"global"`` (the whole map).
        scores: predicted distance from the observation to each node scored this step (the mean of both
            directions with ``NavigatorConfig.symmetric``).
        current_distance: predicted distance to `current_node`.
        best_node, best_distance: the best-scoring node this step (may differ from `current_node`
            because of the hysteresis).
        switched: `current_node` changed this step.
        goal_distance: predicted distance from the observation to the goal image (both directions' mean
            with ``symmetric``).
        replanned: a new path was computed this step; `replan_reason` says why.
    """

    step: int
    current_node: int
    subgoal_node: int | None
    goal_node: int
    target: str
    path: tuple[int, ...]
    nodes_left: int
    path_length: float
    reached: bool
    localisation: str
    scores: dict[int, float]
    current_distance: float
    best_node: int
    best_distance: float
    switched: bool
    goal_distance: float
    replanned: bool
    replan_reason: str | None


@dataclass(frozen=True)
class NavStepOutput(StepOutput):
    """A `StepOutput` toward the navigator's current target, plus the plan state.

    `waypoints`, `relative_pose` and `global_path` are the policy's predictions toward the target image
    (the subgoal node's image, or the goal image on the last stretch), robot frame, metres / radians.
    `distance` is the estimated distance still to drive to the *goal*: the predicted distance to the
    target plus the map distance from the target node to the goal node plus the goal image's predicted
    distance from that node (the policy's own prediction when the target is the goal image). So a loop
    or a `WaypointController(stop_distance=...)` that stops on `distance` stops at the goal, not at a
    subgoal.

    Attributes:
        target_distance: the policy's predicted distance to the target image, metres.
        state: the `PlanState` of this step.
    """

    target_distance: float = math.nan
    state: PlanState | None = None


def _fingerprint(image: Any) -> bytes:
    if hasattr(image, "detach"):
        arr = image.detach().cpu().numpy()
    else:
        arr = np.asarray(image)
    h = hashlib.blake2b(digest_size=16)
    h.update(f"{arr.shape}{arr.dtype}".encode())
    h.update(np.ascontiguousarray(arr).tobytes())
    return h.digest()


def _single(image: Any, name: str, color_order: str) -> np.ndarray:
    arrays, batched = load_images(image, name=name, color_order=color_order)
    if batched:
        raise InvalidInputError(f"{name}: expected one image, got a batch of {len(arrays)}")
    return np.ascontiguousarray(arrays[0])


class TopoNavigator:
    """Navigate to a goal image through a `TopoMap`, with a PIG-Nav policy driving between nodes.

    Args:
        policy: a `Policy` (or any object with ``step_batch(obs, goals)`` returning a batched `StepOutput`
            with the distance head).
        topomap: the map, e.g. `TopoMap.build` of an exploration tour or `TopoMap.load`.
        config: `NavigatorConfig`.

    Not thread-safe: one navigator per robot, stepped from one thread.
    """

    def __init__(self, policy: Any, topomap: TopoMap, config: NavigatorConfig | None = None) -> None:
        if not hasattr(policy, "step_batch"):
            raise InvalidInputError(f"policy must be a Policy (or have step_batch), got {type(policy).__name__}")
        if not isinstance(topomap, TopoMap):
            raise InvalidInputError(f"topomap must be a TopoMap, got {type(topomap).__name__}")
        self.config = config if config is not None else NavigatorConfig()
        if not isinstance(self.config, NavigatorConfig):
            raise ConfigError(f"config must be a NavigatorConfig, got {type(self.config).__name__}")
        self.policy = policy
        self.topomap = topomap
        self.blocked: set[tuple[int, int]] = set()
        self._node_cache: tuple | None = None  # (topomap, policy, model_inputs of every node)
        self._neighbourhoods: tuple | None = None  # (topomap, radius, {node: nodes within the radius})
        self.reset()

    # -- goal and plan --------------------------------------------------------------------------

    def reset(self) -> None:
        """Start a new episode: forget the goal, the plan and where the robot is (the map stays)."""
        self.goal_image: np.ndarray | None = None
        self._goal_input: Any = None  # the goal image, prepared once when the policy can (Policy.prepare)
        self.goal_node: int | None = None
        self.goal_scores: np.ndarray | None = None  # (N,) predicted distance from each node to the goal image
        self.goal_support: np.ndarray | None = None  # (N,) mean of the goal_consensus best scores near each node
        self.current_node: int | None = None
        self.plan: list[int] | None = None
        self.state: PlanState | None = None
        self._goal_key: bytes | None = None
        self._to_goal: np.ndarray | None = None  # (N,) map distance to the goal node
        self._next_hop: np.ndarray | None = None  # (N,) next node toward the goal node
        self._pending_reason: str | None = None
        self._steps = 0
        self._past: list[np.ndarray] = []  # the last frames, newest first, for a policy with context frames

    def set_goal(self, goal_image: Any, *, color_order: str = "rgb") -> int:
        """Localise the goal image in the map and plan to it; returns the goal node.

        Every node is scored against the goal in batches (node image as observation, goal as goal; with
        ``symmetric``, also the other way round, and the two distances averaged; `goal_scores`). The goal
        node is the best-scoring node of the neighbourhood with the most support (`goal_support`, see
        ``NavigatorConfig.goal_consensus``). The robot is localised, and the path computed, at the next `step`.
        """
        goal = _single(goal_image, "goal_image", color_order)
        goal_input = self._prepare(goal)
        nodes = self._nodes_input(range(len(self.topomap.images)))
        scores = self._score_from(nodes, goal_input)
        if self.config.symmetric:
            scores = (scores + self._score(goal_input, nodes).distances) / 2
        support = self._goal_support(scores)
        region = self._neighbourhood(int(np.argmin(support)))
        best = int(region[int(np.argmin(scores[region]))])
        limit = self.config.goal_max_distance
        if limit is not None and scores[best] > limit:
            raise TopoMapError(
                f"the goal image is not near any map node: the best, node {best}, is predicted {scores[best]:.2f} m "
                f"away (goal_max_distance={limit} m); extend the map with a tour past the goal, or raise the limit"
            )
        self.goal_image, self.goal_scores, self.goal_node = goal, scores, best
        self.goal_support = support
        self._goal_input = goal_input
        self._goal_key = _fingerprint(goal_image)
        self._route()
        self.plan = None
        self._pending_reason = "new goal"
        self._steps = 0
        return best

    def _neighbourhood(self, node: int) -> np.ndarray:
        """Nodes within `goal_consensus_radius` of `node` along the map (itself first), cached per map."""
        cache = self._neighbourhoods
        if cache is None or cache[0] is not self.topomap or cache[1] != self.config.goal_consensus_radius:
            cache = self._neighbourhoods = (self.topomap, self.config.goal_consensus_radius, {})
        if node not in cache[2]:
            cache[2][node] = np.asarray(self.topomap.within_distance(node, cache[1]), dtype=np.int64)
        return cache[2][node]

    def _goal_support(self, scores: np.ndarray) -> np.ndarray:
        """(N,) each node's support for being the goal: the mean of the `goal_consensus` best scores among
        its neighbourhood (a neighbourhood with fewer nodes counts the missing ones as the worst score)."""
        k = self.config.goal_consensus
        if k == 1:
            return scores.copy()
        worst = float(scores.max())
        support = np.empty(len(scores))
        for n in range(len(scores)):
            best = np.sort(scores[self._neighbourhood(n)])[:k]
            support[n] = (best.sum() + worst * (k - len(best))) / k
        return support

    def block_edge(self, a: int, b: int) -> None:
        """Never plan through the edge a-b again (e.g. a door found closed); replans at the next step."""
        if self.topomap.edge(a, b) is None:
            raise InvalidInputError(f"nodes {a} and {b} are not joined by an edge of the map")
        self.blocked.add((min(a, b), max(a, b)))
        if self.goal_node is not None:
            self._route()
            self._pending_reason = f"edge {min(a, b)}-{max(a, b)} blocked"

    def _route(self) -> None:
        # Dijkstra from the goal gives every node's route to it (reversed tour hops cost reverse_penalty x);
        # _to_goal is in metres along that route.
        _, self._next_hop, self._to_goal = self.topomap.routes_to(
            self.goal_node, blocked=self.blocked, reverse_penalty=self.config.reverse_penalty
        )

    def path_from(self, node: int) -> list[int]:
        """Shortest path from `node` to the goal node (just ``[node]`` if the goal cannot be reached)."""
        if self._next_hop is None:
            raise TopoMapError("no goal: call set_goal(goal_image) first")
        path = [node]
        if not math.isfinite(self._to_goal[node]):
            return path
        while path[-1] != self.goal_node:
            path.append(int(self._next_hop[path[-1]]))
        return path

    # -- stepping -------------------------------------------------------------------------------

    def step(self, obs: Any, goal: Any = None, *, color_order: str = "rgb") -> NavStepOutput:
        """Localise, (re)plan, pick the target and predict toward it.

        Args:
            obs: the current camera frame (any form `Policy.step` accepts).
            goal: optional goal image; when it differs from the current goal, `set_goal` is called (so a
                loop written for ``policy.step(obs, goal_image)`` works unchanged).
            color_order: ``"bgr"`` for OpenCV frames (applies to `obs` and `goal`).

        Returns:
            `NavStepOutput`: the policy's prediction toward the target, ``distance`` = estimated distance
            to the goal, ``state`` = the `PlanState`.
        """
        if goal is not None and (self._goal_key is None or _fingerprint(goal) != self._goal_key):
            self.set_goal(goal, color_order=color_order)
        if self.goal_image is None:
            raise TopoMapError("no goal: call set_goal(goal_image) first, or pass step(obs, goal_image)")
        frame = _single(obs, "obs", color_order)
        obs = self._prepare(frame)
        cfg, images = self.config, self.topomap.images
        self._steps += 1
        K = int(getattr(self.policy, "context_frames", 0) or 0)
        context = None
        if K:  # the robot's last frames, as `Policy.step` keeps them
            context = [pad_history(self._past, K, np.zeros_like(frame))]  # black: no such frame
            self._past = [frame.copy(), *self._past][:K]  # a copy: a camera may refill its buffer in place

        # Localise: the window around the last node (+ the plan just ahead), then the whole map if lost.
        previous = self.current_node
        if previous is None:
            candidates, mode = list(range(len(images))), "global"
        else:
            candidates, mode = self.topomap.within_hops(previous, cfg.window_hops), "window"
            if self.plan is not None and previous in self.plan:
                ahead = self._plan_ahead(self.plan[self.plan.index(previous) :])
                candidates += [n for n in ahead if n not in candidates]
        scored = self._score(obs, self._nodes_input(candidates, with_goal=True), context)
        distances = self._symmetric(obs, scored.distances, candidates, with_goal=True)
        goal_distance = float(distances[-1])
        scores = {n: float(d) for n, d in zip(candidates, distances[:-1], strict=True)}
        best = min(scores, key=scores.get)
        lost_reason = None
        if mode == "window" and scores[best] > cfg.lost_distance:
            lost_reason = (
                f"lost: no node within {cfg.window_hops} hops of node {previous} is predicted closer "
                f"than lost_distance={cfg.lost_distance} m (best {scores[best]:.2f} m)"
            )
            rest = [n for n in range(len(images)) if n not in scores]
            if rest:
                more = self._score(obs, self._nodes_input(rest), context)
                more_distances = self._symmetric(obs, more.distances, rest)
                scores.update({n: float(d) for n, d in zip(rest, more_distances, strict=True)})
                scored.extend(rest, more)
            best, mode = min(scores, key=scores.get), "global"
        if mode == "global" or scores[best] < scores[previous] - cfg.hysteresis:
            current = best
        else:
            current = previous
        self.current_node = current

        # Plan: keep the path while the robot is on it; replan when off it, lost, or told to.
        reason = self._pending_reason
        if reason is None and self.plan is None:
            reason = "first localisation"
        if reason is None and current not in self.plan:
            reason = (
                f"{lost_reason}; relocalised at node {current}, off the plan"
                if lost_reason
                else f"off the plan: localised at node {current}, which is not on the planned path"
            )
        if reason is not None:
            self.plan = self.path_from(current)
            if len(self.plan) == 1 and current != self.goal_node:
                reason += f"; the goal node {self.goal_node} cannot be reached in the map: driving to the goal image"
        self._pending_reason = None
        path = self.plan[self.plan.index(current) :]

        # Target: a few nodes ahead (not too far), the next one when close, the goal image at the end.
        j = min(cfg.lookahead, len(path) - 1)
        while j > 1 and self.topomap.path_length(path[: j + 1]) > cfg.max_subgoal_distance:
            j -= 1
        while j < len(path) - 1 and scores.get(path[j], math.inf) < cfg.advance_distance:
            j += 1
        path_length = float(self._to_goal[current]) if math.isfinite(self._to_goal[current]) else math.inf
        direct = goal_distance < cfg.direct_distance and (
            cfg.direct_map_distance is None or path_length <= cfg.direct_map_distance
        )
        if j == len(path) - 1 or direct:
            subgoal, target_key = None, "goal"
            out = scored.output(len(candidates))
        else:
            subgoal, target_key = path[j], "node"
            out = scored.output_for(candidates, path[j])
            if out is None:
                out = self._step_batch(obs, self._nodes_input([path[j]]), context)[0]
        target_distance = float(out.distance)
        if subgoal is None:
            remaining = target_distance
        else:
            remaining = target_distance + float(self._to_goal[subgoal]) + float(self.goal_scores[self.goal_node])
        reached = goal_distance < cfg.arrival_distance and path_length <= cfg.arrival_graph_distance

        self.state = PlanState(
            step=self._steps, current_node=current, subgoal_node=subgoal, goal_node=self.goal_node,
            target=target_key, path=tuple(path), nodes_left=len(path) - 1, path_length=path_length,
            reached=reached, localisation=mode, scores=scores, current_distance=scores[current],
            best_node=best, best_distance=scores[best], switched=previous is not None and current != previous,
            goal_distance=goal_distance, replanned=reason is not None, replan_reason=reason,
        )  # fmt: skip
        return NavStepOutput(
            waypoints=out.waypoints, relative_pose=out.relative_pose, distance=remaining,
            global_path=out.global_path, metric_waypoint_spacing=out.metric_waypoint_spacing, stamp=out.stamp,
            target_distance=target_distance, state=self.state,
        )  # fmt: skip

    # -- scoring --------------------------------------------------------------------------------

    def _plan_ahead(self, path: list[int]) -> list[int]:
        """The nodes of `path` the subgoal may reach this step: `lookahead` + 2 nodes, and further while they
        are within `max_subgoal_distance` along the map, so that a run of nodes at one place (a robot that
        looked around in place during the tour: edges of ~0 m) is scored, and passed, in one step."""
        cfg = self.config
        k = min(len(path), cfg.lookahead + 2)
        length = self.topomap.path_length(path[:k])
        while k < len(path) and k < cfg.batch_size:  # at most one batch of candidates
            length += self.topomap.path_length([path[k - 1], path[k]])
            if length > cfg.max_subgoal_distance:
                break
            k += 1
        return path[:k]

    def _distances(self, out: StepOutput, n: int) -> np.ndarray:
        if out.distance is None:
            raise TopoMapError(
                "the policy has no distance head; TopoNavigator localises with it: use a checkpoint "
                "with the distance head on"
            )
        d = np.asarray(out.distance, dtype=np.float64).reshape(-1)
        if d.shape != (n,):
            raise TopoMapError(f"policy.step_batch returned {d.shape[0]} distances for {n} goals")
        return d

    # -- model inputs: node images are preprocessed once per (map, policy) when the policy can --------

    def _prepare(self, image: np.ndarray) -> Any:
        return self.policy.prepare(image) if callable(getattr(self.policy, "prepare", None)) else image

    def _nodes_input(self, nodes: Any, *, with_goal: bool = False) -> Any:
        """The images of `nodes` (then the goal image) as one `step_batch` argument, from the map's
        `model_inputs` (prepared once per map and policy for a `Policy`, the raw frames otherwise)."""
        cache = self._node_cache
        if cache is None or cache[0] is not self.topomap or cache[1] is not self.policy:
            cache = self._node_cache = (self.topomap, self.policy, model_inputs(self.policy, self.topomap.images))
        nodes = list(nodes)
        if not isinstance(cache[2], PreparedImages):
            return take(cache[2], nodes) + ([self.goal_image] if with_goal else [])
        parts = [take(cache[2], nodes)] if nodes else []
        return PreparedImages.concat(parts + [self._goal_input]) if with_goal else PreparedImages.concat(parts)

    def _score_from(self, observations: Any, goal: Any) -> np.ndarray:
        """Predicted distances from each of `observations` (a batch) to the one `goal`, in batches."""
        bs = self.config.batch_size
        parts = [
            self._distances(self.policy.step_batch(observations[s : s + bs], goal), len(observations[s : s + bs]))
            for s in range(0, len(observations), bs)
        ]
        return np.concatenate(parts) if parts else np.zeros(0)

    def _symmetric(self, obs: Any, forward: np.ndarray, nodes: list[int], *, with_goal: bool = False) -> np.ndarray:
        """`forward` (observation -> images), averaged with images -> observation when ``symmetric``."""
        if not self.config.symmetric:
            return forward
        return (forward + self._score_from(self._nodes_input(nodes, with_goal=with_goal), obs)) / 2

    def _step_batch(self, obs: Any, goals: Any, context: Any = None) -> StepOutput:
        """``policy.step_batch``, with `context` (the observation's past frames) for a policy that takes them."""
        if context is None:
            return self.policy.step_batch(obs, goals)
        return self.policy.step_batch(obs, goals, context=context)

    def _score(self, obs: Any, goals: Any, context: Any = None) -> _Scored:
        scored = _Scored(self.config.batch_size)
        for s in range(0, len(goals), self.config.batch_size):
            chunk = goals[s : s + self.config.batch_size]
            out = self._step_batch(obs, chunk, context)
            scored.add(out, self._distances(out, len(chunk)))
        return scored


class _Scored:
    """Batched outputs of one observation against a list of goals, kept so the target's output is reused."""

    def __init__(self, batch_size: int) -> None:
        self.batch_size = batch_size
        self.outs: list[StepOutput] = []
        self.distances = np.zeros(0)
        self.extra: dict[int, tuple[_Scored, int]] = {}

    def add(self, out: StepOutput, distances: np.ndarray) -> None:
        self.outs.append(out)
        self.distances = np.concatenate([self.distances, distances])

    def extend(self, nodes: list[int], other: _Scored) -> None:
        for k, n in enumerate(nodes):
            self.extra[n] = (other, k)

    def output(self, k: int) -> StepOutput:
        return self.outs[k // self.batch_size][k % self.batch_size]

    def output_for(self, candidates: list[int], node: int) -> StepOutput | None:
        if node in candidates:
            return self.output(candidates.index(node))
        if node in self.extra:
            other, k = self.extra[node]
            return other.output(k)
        return None

"""TopoNavigator: localisation hysteresis, driving a plan to arrival, replanning after a kidnap."""

import math

import numpy as np
import pytest

from pignav_sdk import (
    NavigatorConfig,
    NavStepOutput,
    Policy,
    StepOutput,
    TopoMap,
    TopoMapError,
    TopoNavigator,
    WaypointController,
)
from pignav_sdk.errors import ConfigError
from pignav_sdk.topomap import Edge, Node


class World:
    """Places with ground-truth poses; an 'image' of a place is 8 x 8 pixels whose first pixel holds its id."""

    def __init__(self):
        self.places = []

    def image(self, pose):
        self.places.append(tuple(float(v) for v in pose))
        i = len(self.places) - 1
        img = np.full((8, 8, 3), 127, np.uint8)
        img[0, 0, 0], img[0, 0, 1] = i % 256, i // 256
        return img


class FakePolicy:
    """Predicts from the ground truth of a `World`, plus noise: distance, relative pose, straight waypoints."""

    def __init__(self, world, noise=0.04, seed=0):
        self.world, self.noise, self.rng = world, noise, np.random.default_rng(seed)
        self.calls = 0

    @staticmethod
    def ids(images):
        images = list(images) if isinstance(images, list | tuple) or np.asarray(images).ndim == 4 else [images]
        return np.array([int(im[0, 0, 0]) + 256 * int(im[0, 0, 1]) for im in images])

    def step_batch(self, obs, goal):
        self.calls += 1
        io, ig = np.broadcast_arrays(self.ids(obs), self.ids(goal))
        places = np.asarray(self.world.places)
        a, b = places[io], places[ig]
        d = b[:, :2] - a[:, :2]
        c, s = np.cos(a[:, 2]), np.sin(a[:, 2])
        rel = np.stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1], b[:, 2] - a[:, 2]], 1)
        rel[:, :2] += self.rng.normal(0, self.noise, (len(io), 2))
        dist = np.hypot(rel[:, 0], rel[:, 1]) + np.abs(self.rng.normal(0, self.noise, len(io)))
        frac = np.minimum(1.0, 0.25 * np.arange(1, 11)[None, :] / np.maximum(dist[:, None], 1e-6))
        waypoints = np.zeros((len(io), 10, 3))
        waypoints[..., :2] = rel[:, None, :2] * frac[..., None]
        f32 = np.float32
        return StepOutput(waypoints.astype(f32), rel.astype(f32), dist.astype(f32), waypoints.astype(f32), 0.25, 0.0)


def chain_map(world, poses, tours=None):
    """A map built from poses (frames rendered by `world`) with the fake policy."""
    images = [world.image(p) for p in poses]
    return TopoMap.build(images, np.asarray(poses), policy=FakePolicy(world), tours=tours)


def drive(pose, out, step=0.3):
    """Move `step` metres toward the first waypoint (robot frame) and face the direction of travel."""
    x, y = out.waypoints[0, :2]
    heading = pose[2] + math.atan2(y, x)
    dist = min(step, math.hypot(x, y) * 4)
    return (pose[0] + dist * math.cos(heading), pose[1] + dist * math.sin(heading), heading)


def drive_until_reached(nav, world, pose, max_steps):
    """Step `nav` from `pose` (driving with `drive`) until it declares arrival; (final pose, plan states)."""
    states = []
    for _ in range(max_steps):
        out = nav.step(world.image(pose))
        states.append(out.state)
        if out.state.reached:
            break
        pose = drive(pose, out)
    return pose, states


@pytest.fixture
def corridor():
    world = World()
    poses = [(0.5 * i, 0.0, 0.0) for i in range(20)]
    return world, chain_map(world, poses)


def test_constant_observation_never_switches_node(corridor):
    world, topomap = corridor
    goal = world.image((9.5, 0.0, 0.0))
    obs = world.image((2.25, 0.0, 0.0))  # half-way between nodes 4 and 5: noise alone picks the best
    nav = TopoNavigator(FakePolicy(world, noise=0.04, seed=1), topomap)
    nav.set_goal(goal)
    visited = {nav.step(obs).state.current_node for _ in range(100)}
    assert len(visited) == 1 and visited <= {4, 5}
    assert nav.state.switched is False and nav.state.localisation == "window"
    # Without hysteresis the same observation flickers: the test above has teeth.
    flicker = TopoNavigator(FakePolicy(world, noise=0.04, seed=1), topomap, NavigatorConfig(hysteresis=0.0))
    flicker.set_goal(goal)
    assert len({flicker.step(obs).state.current_node for _ in range(100)}) > 1


def test_drives_the_plan_and_declares_arrival(corridor):
    world, topomap = corridor
    goal_pose = (9.6, 0.1, 0.0)
    nav = TopoNavigator(FakePolicy(world), topomap)
    assert nav.set_goal(world.image(goal_pose)) == 19
    pose, states = drive_until_reached(nav, world, (0.0, 0.0, 0.0), max_steps=80)
    assert states[-1].reached and math.hypot(pose[0] - 9.6, pose[1] - 0.1) < 0.45
    nodes = [s.current_node for s in states]
    assert nodes[0] == 0 and nodes == sorted(nodes)  # steady progress, no flicker back
    assert [s.replan_reason for s in states if s.replanned] == ["new goal"]
    assert states[0].path == tuple(range(20)) and states[0].subgoal_node == 2 and states[0].target == "node"
    assert states[-1].target == "goal" and states[-1].subgoal_node is None
    assert all(s.subgoal_node is None or s.subgoal_node > s.current_node for s in states)


def test_step_with_goal_image_stands_in_for_a_policy(corridor):
    world, topomap = corridor
    goal_a, goal_b = world.image((9.5, 0.0, 0.0)), world.image((1.0, 0.0, 0.0))
    obs = world.image((0.0, 0.0, 0.0))
    nav = TopoNavigator(FakePolicy(world), topomap)
    out = nav.step(obs, goal_a)
    assert isinstance(out, NavStepOutput) and isinstance(out, StepOutput)
    assert out.waypoints.shape == (10, 3) and out.state.goal_node == 19
    assert out.distance == pytest.approx(9.5, abs=0.4)  # to the goal, not to the subgoal
    assert out.target_distance == pytest.approx(1.0, abs=0.2)  # to the subgoal, two nodes ahead
    assert nav.step(obs, goal_a.copy()).state.replanned is False  # same goal image: no new goal
    assert nav.step(obs, goal_b).state.goal_node == 2
    cmd = WaypointController().command(out)
    assert cmd.linear > 0 and abs(cmd.angular) < 0.2
    nav.reset()
    with pytest.raises(TopoMapError, match="no goal"):
        nav.step(obs)


def test_replans_after_a_kidnap():
    world = World()
    along_x = [(0.5 * i, 0.0, 0.0) for i in range(20)]  # tour 0: a corridor along x
    along_y = [(5.0, 0.5 * i, math.pi / 2) for i in range(11)]  # tour 1: a side corridor from (5, 0)
    topomap = chain_map(world, along_x + along_y, tours=[0] * 20 + [1] * 11)
    side_end = len(topomap) - 1
    nav = TopoNavigator(FakePolicy(world), topomap)
    nav.set_goal(world.image((9.5, 0.0, 0.0)))
    pose = (1.0, 0.0, 0.0)
    for _ in range(3):
        out = nav.step(world.image(pose))
    assert out.state.current_node == 2 and side_end not in out.state.path
    pose = (5.0, 5.0, -math.pi / 2)  # kidnapped to the end of the side corridor, facing back
    out = nav.step(world.image(pose))
    s = out.state
    assert s.replanned and s.localisation == "global" and s.current_node == side_end
    assert "lost" in s.replan_reason and "off the plan" in s.replan_reason
    assert s.path[0] == side_end and s.path[-1] == 19
    assert any(topomap.nodes[n].tour == 0 and topomap.nodes[n].index >= 10 for n in s.path)
    for _ in range(80):
        if out.state.reached:
            break
        pose = drive(pose, out)
        out = nav.step(world.image(pose))
    assert out.state.reached and math.hypot(pose[0] - 9.5, pose[1]) < 0.45


def test_blocked_edge_replans_the_other_way():
    world = World()
    ring = [(math.cos(a), math.sin(a), a + math.pi / 2) for a in np.linspace(0, 2 * math.pi, 12, endpoint=False)]
    images = [world.image(p) for p in ring]
    edges = [Edge(min(i, (i + 1) % 12), max(i, (i + 1) % 12), 0.52, "consecutive") for i in range(12)]
    topomap = TopoMap(images, [Node(i, 0, i, ring[i]) for i in range(12)], edges)
    nav = TopoNavigator(FakePolicy(world, noise=0.0), topomap)
    nav.set_goal(images[3])
    out = nav.step(world.image(ring[0]))
    assert out.state.path == (0, 1, 2, 3)
    nav.block_edge(1, 2)
    out = nav.step(world.image(ring[0]))
    assert out.state.replan_reason == "edge 1-2 blocked"
    assert out.state.path == (0, 11, 10, 9, 8, 7, 6, 5, 4, 3)


def test_unreachable_goal_node_drives_to_the_goal_image_and_says_so():
    world = World()
    poses = [(0.5 * i, 0.0, 0.0) for i in range(4)] + [(0.5 * i, 6.0, 0.0) for i in range(4)]
    images = [world.image(p) for p in poses]
    edges = [Edge(i, i + 1, 0.5, "consecutive") for i in (0, 1, 2, 4, 5, 6)]  # two separate corridors
    topomap = TopoMap(images, [Node(i, i // 4, i % 4, poses[i]) for i in range(8)], edges)
    nav = TopoNavigator(FakePolicy(world, noise=0.0), topomap)
    nav.set_goal(images[7])
    s = nav.step(world.image((0.0, 0.0, 0.0))).state
    assert s.current_node == 0 and s.goal_node == 7 and s.target == "goal" and s.path == (0,)
    assert "cannot be reached" in s.replan_reason and math.isinf(s.path_length) and not s.reached


def test_goal_far_from_every_node_is_refused(corridor):
    world, topomap = corridor
    nav = TopoNavigator(FakePolicy(world), topomap, NavigatorConfig(goal_max_distance=1.0))
    with pytest.raises(TopoMapError, match="not near any map node"):
        nav.set_goal(world.image((5.0, 8.0, 0.0)))


def test_real_policy_smoke(tiny_config, random_image):
    policy = Policy.from_config(tiny_config(), seed=0)
    images = [random_image(i) for i in range(5)]
    edges = [Edge(i, i + 1, 0.5, "consecutive") for i in range(4)]
    topomap = TopoMap(images, [Node(i, 0, i) for i in range(5)], edges)
    nav = TopoNavigator(policy, topomap)
    out = nav.step(random_image(10), random_image(11))
    assert out.waypoints.shape == (10, 3) and np.isfinite(out.distance)
    assert set(out.state.scores) == set(range(5))


def test_a_look_around_in_place_does_not_stall_the_subgoal():
    """Ten nodes at one place (the tour turned on the spot: edges of ~0 m) are passed in one step: the subgoal
    goes to the first node ahead that is not already reached, and the robot arrives."""
    world = World()
    before = [(0.5 * i, 0.0, 0.0) for i in range(6)]
    spin = [(3.0, 0.0, 2 * math.pi * k / 10) for k in range(10)]
    after = [(3.5 + 0.5 * i, 0.0, 0.0) for i in range(6)]
    poses = before + spin + after
    images = [world.image(p) for p in poses]
    edges = [Edge(i, i + 1, 0.01 if 6 <= i < 15 else 0.5, "consecutive") for i in range(len(poses) - 1)]
    topomap = TopoMap(images, [Node(i, 0, i, p) for i, p in enumerate(poses)], edges)
    nav = TopoNavigator(FakePolicy(world, noise=0.0), topomap)
    nav.set_goal(images[-1])
    pose, states = drive_until_reached(nav, world, (0.0, 0.0, 0.0), max_steps=60)
    assert states[-1].reached and math.hypot(pose[0] - 6.0, pose[1]) < 0.45
    at_spin = [s for s in states if 6 <= s.current_node <= 15]
    assert at_spin and all(s.subgoal_node is None or s.subgoal_node >= 16 for s in at_spin)


def test_direct_distance_drives_to_a_goal_predicted_near(corridor):
    world, topomap = corridor
    goal, obs = world.image((6.0, 0.0, 0.0)), world.image((4.0, 0.0, 0.0))  # 2 m apart, 4 nodes between
    plan = TopoNavigator(FakePolicy(world, noise=0.0), topomap)
    plan.set_goal(goal)
    state = plan.step(obs).state
    assert state.target == "node" and state.nodes_left >= 3  # default: through the nodes to the end of the plan
    direct = TopoNavigator(FakePolicy(world, noise=0.0), topomap, NavigatorConfig(direct_distance=2.5))
    direct.set_goal(goal)
    out = direct.step(obs)
    assert out.state.target == "goal" and out.state.subgoal_node is None
    assert out.waypoints[-1, 0] == pytest.approx(2.0, abs=0.05)  # toward the goal image itself
    far = TopoNavigator(FakePolicy(world, noise=0.0), topomap, NavigatorConfig(direct_distance=1.5))
    far.set_goal(goal)
    assert far.step(obs).state.target == "node"  # 2 m is beyond 1.5 m: still through the nodes
    with pytest.raises(Exception, match="direct_distance"):
        NavigatorConfig(direct_distance=-1.0)


class Fooled(FakePolicy):
    """FakePolicy, except that the pairs (observation place, goal place) in `near` are predicted 0.05 m apart
    (one direction only: a look-alike, or a far goal a short-goal model calls near)."""

    def __init__(self, world, near, **kw):
        super().__init__(world, noise=0.0, **kw)
        self.near = set(near)

    def step_batch(self, obs, goal):
        out = super().step_batch(obs, goal)
        io, ig = np.broadcast_arrays(self.ids(obs), self.ids(goal))
        hit = np.array([(a, b) in self.near for a, b in zip(io, ig, strict=True)])
        distance = np.where(hit, 0.05, out.distance).astype(np.float32)
        return StepOutput(out.waypoints, out.relative_pose, distance, out.global_path, 0.25, 0.0)


def test_symmetric_scores_see_through_a_one_way_look_alike(corridor):
    world, topomap = corridor
    goal = world.image((9.25, 0.0, 0.0))  # between nodes 18 and 19; node 2 "looks like" it seen one way
    goal_id, node2 = len(world.places) - 1, 2
    fooled = {(node2, goal_id)}
    one_way = TopoNavigator(Fooled(world, fooled), topomap, NavigatorConfig(symmetric=False, goal_consensus=1))
    assert one_way.set_goal(goal) == 2  # fooled
    both = TopoNavigator(Fooled(world, fooled), topomap, NavigatorConfig(goal_consensus=1))
    assert both.set_goal(goal) in (18, 19) and both.config.symmetric  # the default scores both directions
    assert both.goal_scores[2] == pytest.approx((0.05 + 8.25) / 2, abs=0.01)  # the mean of the two directions
    with pytest.raises(Exception, match="symmetric"):
        NavigatorConfig(symmetric=1)


def test_direct_map_distance_ignores_a_far_goal_predicted_near(corridor):
    world, topomap = corridor
    goal, obs = world.image((9.5, 0.0, 0.0)), world.image((1.0, 0.0, 0.0))  # 8.5 m apart along the corridor
    lie = {(len(world.places) - 1, len(world.places) - 2), (len(world.places) - 2, len(world.places) - 1)}
    trusting = TopoNavigator(Fooled(world, lie), topomap, NavigatorConfig(direct_distance=2.5))
    trusting.set_goal(goal)
    assert trusting.step(obs).state.target == "goal"  # believes the 0.05 m and drives at the goal image
    gated = TopoNavigator(Fooled(world, lie), topomap, NavigatorConfig(direct_distance=2.5, direct_map_distance=3.0))
    gated.set_goal(goal)
    state = gated.step(obs).state
    assert state.target == "node" and state.path_length > 3.0  # the map says 8 m: through the nodes
    near = world.image((8.0, 0.0, 0.0))
    assert gated.step(near).state.target == "goal"  # truly near: 1.5 m on the map, goal predicted 1.5 m
    with pytest.raises(Exception, match="direct_map_distance"):
        NavigatorConfig(direct_map_distance=0.0)


def test_goal_consensus_sees_through_a_look_alike_that_fools_both_directions(corridor):
    world, topomap = corridor
    goal = world.image((9.25, 0.0, 0.0))  # between nodes 18 and 19; node 2 looks like it, seen either way
    goal_id = len(world.places) - 1
    fooled = {(2, goal_id), (goal_id, 2)}
    single = TopoNavigator(Fooled(world, fooled), topomap, NavigatorConfig(goal_consensus=1))
    assert single.set_goal(goal) == 2  # symmetric scores alone are fooled
    nav = TopoNavigator(Fooled(world, fooled), topomap)  # the default: two neighbours must agree
    assert nav.config.goal_consensus == 2
    assert nav.set_goal(goal) in (18, 19)
    assert nav.goal_scores[2] == pytest.approx(0.05, abs=1e-6)  # node 2 still scores best on its own...
    assert nav.goal_support[2] > 3.0  # ...but its best neighbour (0.5 m away) sees the goal ~6.8 m off: the mean
    assert nav.goal_support[nav.goal_node] < 1.0
    # a map too sparse for neighbourhoods (every node alone within the radius) falls back to the best node
    sparse = TopoNavigator(Fooled(world, fooled), topomap, NavigatorConfig(goal_consensus_radius=0.1))
    assert sparse.set_goal(goal) == 2
    for bad in (0, 1.5, True):
        with pytest.raises(ConfigError, match="goal_consensus"):
            NavigatorConfig(goal_consensus=bad)
    with pytest.raises(ConfigError, match="goal_consensus_radius"):
        NavigatorConfig(goal_consensus_radius=0.0)


def test_reverse_penalty_config():
    assert NavigatorConfig().reverse_penalty == 1.0  # plain shortest paths unless asked
    assert NavigatorConfig(reverse_penalty=2.0).reverse_penalty == 2.0
    for bad in (0.5, 0, -1, math.inf, "2", True):
        with pytest.raises(ConfigError, match="reverse_penalty"):
            NavigatorConfig(reverse_penalty=bad)


class ContextPolicy(FakePolicy):
    """A fake policy that takes two context frames and records which it was given with each observation."""

    context_frames = 2

    def __init__(self, world, **kw):
        super().__init__(world, **kw)
        self.seen = []  # (observation id, context ids or None) of every call

    def step_batch(self, obs, goal, context=None):
        ids = None if context is None else tuple(-1 if not f.any() else int(self.ids(f)[0]) for f in context[0])
        self.seen.append((int(self.ids(obs)[0]), ids))
        return super().step_batch(obs, goal)


def test_navigator_gives_a_context_policy_the_robots_last_frames(corridor):
    world, topomap = corridor
    policy = ContextPolicy(world, noise=0.0)
    nav = TopoNavigator(policy, topomap)
    nav.set_goal(world.image((9.5, 0.0, 0.0)))
    frames = [world.image((0.3 * i, 0.0, 0.0)) for i in range(4)]
    ids = [int(FakePolicy.ids(f)[0]) for f in frames]
    expected = {ids[0]: (-1, -1), ids[1]: (ids[0], -1), ids[2]: (ids[1], ids[0]),
                ids[3]: (ids[2], ids[1])}  # fmt: skip  (-1: a black frame, "no such frame")
    for f in frames:
        policy.seen.clear()
        nav.step(f)
        with_obs = [ctx for o, ctx in policy.seen if o in expected]
        assert with_obs and all(ctx == expected[o] for o, ctx in policy.seen if o in expected)
    # the goal's own scoring (set_goal: the goal image as observation) never gets the robot's frames
    policy.seen.clear()
    nav.set_goal(world.image((8.0, 0.0, 0.0)))
    assert policy.seen and all(ctx is None for _, ctx in policy.seen)
    nav.reset()  # a new episode: no history
    policy.seen.clear()
    nav.set_goal(world.image((9.5, 0.0, 0.0)))
    nav.step(frames[3])
    assert (ids[3], (-1, -1)) in policy.seen

"""TopoMap: graph building (consecutive edges, loop closures, look-alikes), Dijkstra, save/load."""

import json
import math

import numpy as np
import pytest

from pignav_sdk import Policy, StepOutput, TopoMap, TopoMapBuildConfig
from pignav_sdk.errors import ConfigError, InvalidInputError, TopoMapError
from pignav_sdk.topomap import Edge, Node, select_keyframes


def place_image(place: int) -> np.ndarray:
    """An 8 x 8 RGB image whose first pixel encodes a place id (what the fake policy 'recognises')."""
    img = np.full((8, 8, 3), 127, np.uint8)
    img[0, 0, 0], img[0, 0, 1] = place % 256, place // 256
    return img


class FakePolicy:
    """A policy whose predictions come from the ground-truth place poses, plus noise and look-alike confusion.

    `lookalikes` maps (obs place, goal place) -> where the model believes the goal is, relative to
    the observation (x, y m): a look-alike confusion, which can be one-sided.
    """

    def __init__(self, places, *, noise=0.03, lookalikes=None, relative_pose=True, seed=0):
        self.places = np.asarray(places, np.float64)
        self.noise = noise
        self.lookalikes = dict(lookalikes or {})
        self.relative_pose = relative_pose
        self.rng = np.random.default_rng(seed)
        self.calls = 0
        self.pairs = 0

    @staticmethod
    def ids(images):
        images = list(images) if isinstance(images, list | tuple) or np.asarray(images).ndim == 4 else [images]
        return np.array([int(im[0, 0, 0]) + 256 * int(im[0, 0, 1]) for im in images])

    def step_batch(self, obs, goal):
        io, ig = np.broadcast_arrays(self.ids(obs), self.ids(goal))
        self.calls += 1
        self.pairs += len(io)
        a, b = self.places[io], self.places[ig]
        d = b[:, :2] - a[:, :2]
        c, s = np.cos(a[:, 2]), np.sin(a[:, 2])
        rel = np.stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1], b[:, 2] - a[:, 2]], 1)
        for k, (i, j) in enumerate(zip(io, ig, strict=True)):
            if (int(i), int(j)) in self.lookalikes:
                rel[k, :2], rel[k, 2] = self.lookalikes[(int(i), int(j))], 0.0
        rel[:, :2] += self.rng.normal(0, self.noise, (len(io), 2))
        dist = np.hypot(rel[:, 0], rel[:, 1]) + np.abs(self.rng.normal(0, self.noise, len(io)))
        B = len(io)
        return StepOutput(
            np.zeros((B, 10, 3), np.float32),
            rel.astype(np.float32) if self.relative_pose else None,
            dist.astype(np.float32),
            np.zeros((B, 10, 3), np.float32),
            0.25,
            0.0,
        )


def loop_tour(laps_extra=6, spacing=0.5, length=6.0, width=3.0):
    """Ground-truth poses around a `length` x `width` rectangle, one lap plus `laps_extra` frames again."""
    perimeter = 2 * (length + width)
    n = int(round(perimeter / spacing))
    poses = []
    for k in range(n + laps_extra):
        s = (k % n) * spacing
        if s < length:
            poses.append((s, 0.0, 0.0))
        elif s < length + width:
            poses.append((length, s - length, math.pi / 2))
        elif s < 2 * length + width:
            poses.append((length - (s - length - width), width, math.pi))
        else:
            poses.append((0.0, width - (s - 2 * length - width), -math.pi / 2))
    return np.array(poses), n


def drifting_odometry(truth, yaw_bias=0.004):
    """Integrate the true motion with a small yaw bias per step: odometry that drifts."""
    odom = [truth[0].copy()]
    for k in range(1, len(truth)):
        d = truth[k, :2] - truth[k - 1, :2]
        c, s = np.cos(truth[k - 1, 2]), np.sin(truth[k - 1, 2])
        local = np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1]])
        dyaw = math.remainder(truth[k, 2] - truth[k - 1, 2], math.tau)
        yaw = odom[-1][2]
        c, s = np.cos(yaw), np.sin(yaw)
        odom.append(
            np.array(
                [
                    odom[-1][0] + c * local[0] - s * local[1],
                    odom[-1][1] + s * local[0] + c * local[1],
                    yaw + dyaw + yaw_bias,
                ]
            )
        )
    return np.array(odom)


def closures(topomap):
    return {(e.a, e.b) for e in topomap.edges if e.kind == "closure"}


@pytest.fixture
def loop():
    truth, n = loop_tour()
    images = [place_image(i) for i in range(len(truth))]
    return truth, n, images


def test_consecutive_edges_follow_the_tour_with_odometry_weights(loop):
    truth, n, images = loop
    topomap = TopoMap.build(images, truth, policy=FakePolicy(truth))
    cons = [e for e in topomap.edges if e.kind == "consecutive"]
    assert [(e.a, e.b) for e in cons] == [(i, i + 1) for i in range(len(truth) - 1)]
    assert all(e.weight == pytest.approx(0.5) for e in cons)
    assert all(e.evidence["odometry_distance"] == pytest.approx(0.5) for e in cons)
    assert [nd.index for nd in topomap.nodes] == list(range(len(truth)))


def test_true_loop_closure_found_despite_odometry_drift(loop):
    truth, n, images = loop
    odom = drifting_odometry(truth)
    assert np.hypot(*(odom[n, :2] - truth[n, :2])) > 0.4  # the drift is real
    topomap = TopoMap.build(images, odom, policy=FakePolicy(truth))
    found = closures(topomap)
    for k in range(6):  # the second pass over the first six frames closes the loop
        assert (k, n + k) in found
    for a, b in found:  # every closure joins places that really are close
        assert np.hypot(*(truth[a, :2] - truth[b, :2])) < 0.8
        assert abs(topomap.nodes[a].index - topomap.nodes[b].index) >= 4
    e = topomap.edge(2, n + 2)
    assert e.weight < 0.2 and e.evidence["odometry_error"] <= e.evidence["odometry_tolerance"]
    path, metres = topomap.shortest_path(n + 5, 0)  # across the closure, not around the loop
    assert metres < 3.0 and len(path) <= 7


def test_lookalikes_rejected_by_odometry(loop):
    truth, n, images = loop
    # Places 6 and 24 (opposite sides, 3 m apart) and 3 and 15 (5 m apart) look alike, both ways, consistently.
    fake = {
        (6, 24): (0.3, 0.0),
        (24, 6): (-0.3, 0.0),
        (3, 15): (0.2, 0.0),
        (15, 3): (-0.2, 0.0),
        (12, 20): (0.3, 0.0),
        (20, 12): (-0.3, 0.0),
    }
    topomap = TopoMap.build(
        images, truth, policy=FakePolicy(truth, lookalikes=fake), config=TopoMapBuildConfig(odometry_drift=0.0)
    )
    found = closures(topomap)
    assert not {(6, 24), (3, 15), (12, 20)} & found
    assert topomap.info["rejected"]["odometry_prefilter"] > 0
    # Without odometry the same, perfectly consistent confusion cannot be told apart from a real closure...
    blind = TopoMap.build(images, None, policy=FakePolicy(truth, lookalikes=fake))
    assert (6, 24) in closures(blind)


def test_lookalikes_rejected_by_relative_pose_disagreeing_with_odometry(loop):
    truth, n, images = loop
    # A second tour of one frame, 1.2 m to the left of place 4: near enough to pass the odometry prefilter.
    places = np.vstack([truth, [[2.0, 1.2, 0.0]]])
    extra = len(truth)
    images = images + [place_image(extra)]
    fake = {(4, extra): (0.4, 0.0), (extra, 4): (-0.4, 0.0)}
    tours = np.r_[np.zeros(len(truth), int), 1]
    topomap = TopoMap.build(
        images,
        places,
        policy=FakePolicy(places, lookalikes=fake),
        tours=tours,
        config=TopoMapBuildConfig(odometry_drift=0.0),
    )
    assert (4, extra) not in closures(topomap)
    assert topomap.info["rejected"]["odometry"] >= 1


def test_without_odometry_one_sided_lookalikes_rejected_and_true_closure_found(loop):
    truth, n, images = loop
    fake = {(6, 24): (0.2, 0.0), (3, 15): (0.3, 0.1)}  # confused in one direction only
    policy = FakePolicy(truth, lookalikes=fake)
    topomap = TopoMap.build(images, None, policy=policy)
    found = closures(topomap)
    assert not {(6, 24), (3, 15)} & found
    assert (2, n + 2) in found
    for a, b in found:
        assert np.hypot(*(truth[a, :2] - truth[b, :2])) < 0.8
    assert topomap.info["has_poses"] is False
    # Batched: a call scores up to batch_size pairs; never one call per pair.
    assert policy.calls == topomap.info["policy_calls"] < policy.pairs / 30


def test_asymmetric_and_cycle_inconsistent_pairs_rejected():
    places = np.array([[0, 0, 0], [0.5, 0, 0], [1.0, 0, 0], [1.5, 0, 0], [2.0, 0, 0], [2.5, 0, 0.0]])
    images = [place_image(i) for i in range(6)]
    # 0 <-> 5: small both ways but wildly inconsistent relative poses (cycle error ~1 m)
    fake = {(0, 5): (0.5, 0.0), (5, 0): (0.5, 0.0)}
    topomap = TopoMap.build(
        images,
        None,
        policy=FakePolicy(places, noise=0.0, lookalikes=fake),
        config=TopoMapBuildConfig(min_separation=2.4),
    )
    assert (0, 5) not in closures(topomap)
    assert topomap.info["rejected"]["cycle"] == 1


def test_multiple_tours_join_through_closures():
    a = np.array([[x, 0.0, 0.0] for x in np.arange(0, 5, 0.5)])
    b = np.array([[2.0, y, math.pi / 2] for y in np.arange(0, 4, 0.5)])  # crosses tour a at (2, 0)
    places = np.vstack([a, b])
    images = [place_image(i) for i in range(len(places))]
    tours = np.r_[np.zeros(len(a), int), np.ones(len(b), int)]
    topomap = TopoMap.build(images, places, policy=FakePolicy(places), tours=tours)
    assert {n.tour for n in topomap.nodes} == {0, 1}
    assert [n.index for n in topomap.nodes][len(a)] == 0
    cross = [e for e in topomap.edges if e.kind == "closure" and "tours" in e.evidence]
    assert cross, "the two tours must be joined"
    path, _ = topomap.shortest_path(0, len(places) - 1)
    assert any(topomap.nodes[i].tour == 1 for i in path)


def test_real_policy_batching_path(tiny_config, random_image):
    policy = Policy.from_config(tiny_config(), seed=0)
    calls = []
    step_batch = policy.step_batch

    def counting(obs, goal, **kw):
        calls.append((len(obs), len(goal)))
        return step_batch(obs, goal, **kw)

    policy.step_batch = counting
    images = [random_image(i) for i in range(6)]
    cfg = TopoMapBuildConfig(min_separation=0.0, batch_size=8, closure_distance=10.0)
    topomap = TopoMap.build(images, policy=policy, config=cfg)
    cons = [e for e in topomap.edges if e.kind == "consecutive"]
    assert [(e.a, e.b) for e in cons] == [(i, i + 1) for i in range(5)]
    # 5 consecutive pairs x 2 directions in 2 calls, 15 candidate pairs x 2 in 4 calls
    assert calls == [(8, 8), (2, 2), (8, 8), (8, 8), (8, 8), (6, 6)]
    assert topomap.info["policy_calls"] == 6
    single = policy.step(images[0], images[1])
    assert cons[0].evidence["d_ab"] == pytest.approx(float(single.distance), abs=1e-4)


def test_dijkstra_on_a_hand_made_graph():
    #   0 --1.0-- 1 --1.0-- 2
    #   |                   |
    #  0.5                 5.0
    #   |                   |
    #   3 --0.5-- 4 --0.5-- 5       6 (isolated)
    w = {(0, 1): 1.0, (1, 2): 1.0, (0, 3): 0.5, (3, 4): 0.5, (4, 5): 0.5, (2, 5): 5.0}
    edges = [Edge(a, b, x, "consecutive") for (a, b), x in w.items()]
    nodes = [Node(i, 0, i) for i in range(7)]
    topomap = TopoMap([place_image(i) for i in range(7)], nodes, edges)
    assert topomap.shortest_path(2, 5) == ([2, 1, 0, 3, 4, 5], pytest.approx(3.5))
    assert topomap.shortest_path(4, 4) == ([4], 0.0)
    path, cost = topomap.shortest_path(2, 5, blocked=[(0, 3)])
    assert path == [2, 5] and cost == pytest.approx(5.0)
    dist, prev = topomap.dijkstra(0)
    np.testing.assert_allclose(dist[:6], [0, 1, 2, 0.5, 1.0, 1.5])
    assert math.isinf(dist[6]) and prev[6] == -1 and prev[5] == 4
    assert topomap.path_length([2, 1, 0]) == pytest.approx(2.0)
    with pytest.raises(TopoMapError, match="no path from node 0 to node 6"):
        topomap.shortest_path(0, 6)
    with pytest.raises(InvalidInputError, match=r"node must be an integer id in \[0, 6\]"):
        topomap.shortest_path(0, 7)
    assert sorted(topomap.within_hops(0, 1)) == [0, 1, 3]
    assert len(topomap.components()) == 2


def test_save_load_round_trip(tmp_path, loop):
    truth, n, images = loop
    rgb = [np.dstack([im[..., 0], np.full((8, 8), i, np.uint8), im[..., 2]]) for i, im in enumerate(images)]
    for im, orig in zip(rgb, images, strict=True):
        im[0, 0] = orig[0, 0]
    topomap = TopoMap.build(rgb, drifting_odometry(truth), policy=FakePolicy(truth))
    topomap.save(tmp_path / "map")
    loaded = TopoMap.load(tmp_path / "map")
    assert loaded.nodes == topomap.nodes and loaded.edges == topomap.edges
    assert loaded.info == json.loads(json.dumps(topomap.info))
    for a, b in zip(loaded.images, topomap.images, strict=True):
        np.testing.assert_array_equal(a, b)
    data = json.loads((tmp_path / "map" / "graph.json").read_text())
    assert data["nodes"][3]["image"] == "frames/000003.png" and len(data["nodes"][3]["pose"]) == 3
    assert {e["kind"] for e in data["edges"]} == {"consecutive", "closure"}
    assert "d_ab" in data["edges"][-1]["evidence"]
    with pytest.raises(TopoMapError, match="overwrite=True"):
        topomap.save(tmp_path / "map")
    topomap.save(tmp_path / "map", image_format="jpg", overwrite=True)
    assert TopoMap.load(tmp_path / "map").edges == topomap.edges


def test_load_errors_say_what_is_wrong(tmp_path):
    with pytest.raises(TopoMapError, match="no graph.json"):
        TopoMap.load(tmp_path)
    (tmp_path / "graph.json").write_text(json.dumps({"format": "pignav-topomap", "version": 99}))
    with pytest.raises(TopoMapError, match="version 99"):
        TopoMap.load(tmp_path)


def test_build_input_errors(loop):
    truth, n, images = loop
    policy = FakePolicy(truth)
    with pytest.raises(InvalidInputError, match=r"poses must have shape \(42, 3\)"):
        TopoMap.build(images, truth[:-1], policy=policy)
    with pytest.raises(InvalidInputError, match="single image"):
        TopoMap.build(images[0], policy=policy)
    with pytest.raises(InvalidInputError, match="step_batch"):
        TopoMap.build(images, policy=object())


def test_select_keyframes():
    poses = np.array([[0, 0, 0], [0.1, 0, 0], [0.6, 0, 0], [0.7, 0, 0], [0.7, 0, 1.0], [0.8, 0, 1.0]])
    np.testing.assert_array_equal(select_keyframes(poses, min_distance=0.5), [0, 2, 4, 5])
    np.testing.assert_array_equal(select_keyframes(poses, tours=[0, 0, 0, 1, 1, 1]), [0, 2, 3, 4, 5])


def two_lanes(gap=1.2, n=13, spacing=0.5, second_yaw=0.0):
    """Two tours in one odometry frame: east along y=0, then along y=gap (facing `second_yaw`)."""
    xs = np.arange(n) * spacing
    first = np.stack([xs, np.zeros(n), np.zeros(n)], 1)
    second = np.stack([xs if second_yaw == 0.0 else xs[::-1], np.full(n, gap), np.full(n, second_yaw)], 1)
    poses = np.concatenate([first, second])
    return poses, np.repeat([0, 1], n), [place_image(i) for i in range(2 * n)]


def test_odometry_links_join_parallel_lanes_and_shorten_routes():
    poses, tours, images = two_lanes()
    plain = TopoMap.build(images, poses, policy=FakePolicy(poses), tours=tours)
    assert closures(plain) == set()  # 1.2 m apart: never within the 0.75 m closure distance
    assert len(plain.components()) == 2
    cfg = TopoMapBuildConfig(link_distance=1.5)
    linked = TopoMap.build(images, poses, policy=FakePolicy(poses), tours=tours, config=cfg)
    links = [e for e in linked.edges if e.kind == "closure"]
    assert links and all(e.evidence["rule"] == "odometry" for e in links)
    for e in links:  # odometric distance within the limit, weighted by it
        d = math.hypot(*(poses[e.b, :2] - poses[e.a, :2]))
        assert d <= 1.5 + 1e-9 and e.weight == pytest.approx(d, abs=1e-4)
        assert e.evidence["d_ab"] <= e.evidence["model_limit"] and e.evidence["d_ba"] <= e.evidence["model_limit"]
    assert (0, 13) in closures(linked)  # the two lanes' first frames, 1.2 m apart
    assert len(linked.components()) == 1
    path, metres = linked.shortest_path(0, 13)
    assert metres == pytest.approx(1.2, abs=1e-3)
    assert linked.info["links"]["accepted"] == len(links)
    assert linked.info["links"]["rejected_by_model"] == 0


def test_odometry_links_need_the_model_and_similar_headings():
    poses, tours, images = two_lanes()
    n = len(poses) // 2
    # a wall between the lanes: the model sees nothing of the other lane and predicts it far
    walled = {(i, j): (6.0, 0.0) for i in range(n) for j in range(n, 2 * n)}
    walled.update({(j, i): (6.0, 0.0) for i in range(n) for j in range(n, 2 * n)})
    cfg = TopoMapBuildConfig(link_distance=1.5)
    topomap = TopoMap.build(images, poses, policy=FakePolicy(poses, lookalikes=walled), tours=tours, config=cfg)
    assert closures(topomap) == set()
    assert topomap.info["links"]["candidates"] > 0
    assert topomap.info["links"]["rejected_by_model"] == topomap.info["links"]["candidates"]
    # lanes driven in opposite directions: close by odometry, but views facing away from each other
    poses, tours, images = two_lanes(second_yaw=math.pi)
    topomap = TopoMap.build(images, poses, policy=FakePolicy(poses), tours=tours, config=cfg)
    assert closures(topomap) == set()
    relaxed = TopoMapBuildConfig(link_distance=1.5, link_max_yaw=math.pi)
    assert closures(TopoMap.build(images, poses, policy=FakePolicy(poses), tours=tours, config=relaxed))


def test_odometry_links_only_between_comparable_poses():
    poses, tours, images = two_lanes()
    cfg = TopoMapBuildConfig(link_distance=1.5, shared_pose_frame=False)  # each tour's odometry its own frame
    topomap = TopoMap.build(images, poses, policy=FakePolicy(poses), tours=tours, config=cfg)
    assert closures(topomap) == set()
    assert TopoMap.build(images, None, policy=FakePolicy(poses), tours=tours, config=TopoMapBuildConfig(
        link_distance=1.5)).info.get("links", {}).get("accepted", 0) == 0


@pytest.mark.parametrize("field,value", [("link_distance", 0.0), ("link_distance", -1), ("link_distance", "1"),
                                         ("link_max_yaw", -0.1), ("link_max_yaw", 4.0), ("link_max_yaw", None)])
def test_link_config_errors(field, value):
    with pytest.raises(ConfigError, match=field):
        TopoMapBuildConfig(**{field: value})


def test_within_distance_is_bounded_along_the_map():
    poses, tours, images = two_lanes()
    topomap = TopoMap.build(images, poses, policy=FakePolicy(poses), tours=tours)  # two chains, 0.5 m steps
    assert topomap.within_distance(0, 0.0) == [0]
    assert topomap.within_distance(0, 1.0) == [0, 1, 2]  # nearest first
    assert topomap.within_distance(5, 0.6) == [5, 4, 6] or topomap.within_distance(5, 0.6) == [5, 6, 4]
    assert 13 not in topomap.within_distance(0, 10.0)  # the other lane: not joined without links
    with pytest.raises(InvalidInputError, match="radius"):
        topomap.within_distance(0, -1.0)


def test_routes_avoid_images_facing_away_from_travel():
    # a corridor driven east (nodes 0-12, facing east) and back west (13-25, facing west), 0.6 m apart, joined
    # at both ends: going west from the east end, plain Dijkstra may take either lane; with the penalty the
    # route takes the lane whose images face west
    poses, tours, images = two_lanes(gap=0.6, second_yaw=math.pi)
    edges = [Edge(i, i + 1, 0.5, "consecutive") for i in range(12)] + [Edge(i, i + 1, 0.5, "consecutive")
                                                                        for i in range(13, 25)]
    edges += [Edge(12, 13, 0.6, "closure"), Edge(0, 25, 0.6, "closure")]
    nodes = [Node(i, int(tours[i]), i % 13, tuple(p)) for i, p in enumerate(poses)]
    topomap = TopoMap(images, nodes, edges)
    plain_cost, plain_next, plain_m = topomap.routes_to(0)
    assert plain_next[12] == 11 and plain_m[12] == pytest.approx(6.0)  # back along the east lane, facing away
    cost, nxt, metres = topomap.routes_to(0, reverse_penalty=2.0)
    assert nxt[12] == 13  # across to the west lane, whose images face the way it goes
    assert metres[12] == pytest.approx(0.6 + 6.0 + 0.6) and cost[12] == pytest.approx(metres[12])  # none faces away
    assert plain_cost[12] == pytest.approx(6.0) and topomap.routes_to(12, reverse_penalty=2.0)[0][0] == pytest.approx(
        6.0)  # eastward along the east lane: nothing to avoid
    assert cost[0] == 0 and nxt[0] == -1
    assert topomap.hop_faces_away(12, 11) and not topomap.hop_faces_away(11, 12)  # east lane's images face east
    assert not topomap.hop_faces_away(12, 13)  # across: sideways to the image
    with pytest.raises(TopoMapError, match="not joined"):
        topomap.hop_faces_away(0, 5)
    # without poses the tour order says which way a consecutive edge faces
    bare = TopoMap(images, [Node(n.id, n.tour, n.index) for n in nodes], edges)
    assert bare.routes_to(0, reverse_penalty=2.0)[1][12] == 13
    with pytest.raises(InvalidInputError, match="reverse_penalty"):
        topomap.routes_to(0, reverse_penalty=0.5)

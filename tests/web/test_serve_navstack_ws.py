"""The web demo's navigation-stack controls over the websocket, as the browser sends them: the Guard checkbox,
the Explore button (here: the cached map loads), the Mode dropdown, and a click-set goal planned through the
graph, which the page draws."""

from __future__ import annotations

import pytest
from pignav_demo import explore
from pignav_demo.navstack import policy_fingerprint
from pignav_demo.robot import World

from pignav_sdk import PigNavConfig, Policy, TopoMap


@pytest.fixture(scope="module")
def tiny_ckpt(tmp_path_factory):
    d = tmp_path_factory.mktemp("ckpt") / "tiny"
    Policy.from_config(PigNavConfig(size="tiny", image_size=32, patch_size=8, depth=1), seed=0).save_pretrained(d)
    return d


def _cache_small_map(policy, map_dir) -> None:
    with World(0, image_size=32) as world:
        tour = explore.plan_tour(world)
        keep = explore.keyframes(tour.poses)[::6]
        frames = [world.render(p) for p in tour.poses[keep]]
        topomap = TopoMap.build(frames, tour.poses[keep], policy=policy, config=explore.build_config())
        topomap.save(explore.map_cache_path(world, policy_fingerprint(policy), map_dir))


def test_guard_explore_mode_and_a_goal_through_the_graph(tiny_ckpt, tmp_path, web):
    from pignav_demo.serve import DemoServer

    _cache_small_map(Policy.from_pretrained(tiny_ckpt), tmp_path)
    demo = DemoServer(model=str(tiny_ckpt), scene=0, port=0, image_size=32, map_dir=tmp_path, step_hz=30.0)
    names: set[str] = set()

    class Client(web.ViserTestClient):
        def _handle(self, m):
            if isinstance(m, dict) and isinstance(m.get("name"), str):
                names.add(m["name"])
            super()._handle(m)

    try:
        client = Client(demo.port)
        try:
            client.wait_for_text("Status:")
            assert "mode direct" in client.text()

            def gui(handle, value) -> None:  # what the browser sends when a control changes
                client.send({"type": "GuiUpdateMessage", "uuid": handle._impl.uuid, "updates": {"value": value}})

            gui(demo.view.chk_guard, True)
            client.wait_for_text("mode direct + guard", timeout=10)
            gui(demo.view.btn_explore, True)
            client.wait_for_text("Map ready", timeout=30)
            assert "loaded from the cache" in client.text()
            gui(demo.view.dd_mode, "topomap")
            client.wait_for_text("mode topomap + guard", timeout=10)
            origin, direction, _ = web.floor_goal_ray(demo)
            client.click(origin, direction)
            client.wait_for_text("Goal set at", timeout=20)
            txt = client.wait_for_text("map: at node", timeout=30)
            assert "guard:" in txt
            drawn = ["/map/nodes", "/map/consecutive", "/map/current"]
            if len(demo.sim.snapshot().plan_points) > 1:  # a random-init model may localise at the goal node
                drawn.append("/map/plan")
            for name in drawn:
                assert name in names, f"{name} was not drawn; drawn: {sorted(n for n in names if 'map' in n)}"
        finally:
            client.close()
    finally:
        demo.close()

"""Scene generation: determinism, size, connectivity, the occupancy grid."""

import json

import numpy as np
import pytest
from pignav_demo.expert import Planner
from pignav_demo.scene import SceneDescription, SceneError, generate_scene, occupancy_grid
from pignav_demo.textures import KINDS, TextureSpec, render_texture


def test_same_seed_same_bytes():
    a, b = generate_scene(3), generate_scene(3)
    assert a.description.to_json() == b.description.to_json()
    assert a.digest() == b.digest()
    assert generate_scene(4).digest() != a.digest()


def test_json_round_trip():
    sc = generate_scene(1)
    d = SceneDescription.from_dict(json.loads(sc.description.to_json()))
    assert d.to_json() == sc.description.to_json()


@pytest.mark.parametrize("seed", [0, 1, 2, 7])
def test_apartment_shape(seed):
    d = generate_scene(seed).description
    x0, y0, x1, y1 = d.bounds
    assert 100 <= (x1 - x0) * (y1 - y0) <= 200
    rooms = [r for r in d.rooms if r.kind != "corridor"]
    assert len(rooms) >= 5
    assert any(r.kind == "corridor" for r in d.rooms)
    assert len(d.doors) >= len(rooms)
    assert sum(b.name not in ("wall", "floor", "ceiling", "lintel", "poster") for b in d.boxes) > 30
    assert len(d.props) >= 3
    # every room's floor and walls have their own texture
    assert len({d.textures[f"wall_{r.name}"] for r in d.rooms}) == len(d.rooms)


def test_every_room_reachable():
    sc = generate_scene(0)
    pl = Planner(sc.occupancy())
    for r in sc.description.rooms:
        sl = pl.grid.world_to_cell(np.array([r.rect[0], r.rect[2]]), np.array([r.rect[1], r.rect[3]]))
        sub = pl.free[sl[0][0]:sl[0][1], sl[1][0]:sl[1][1]]
        assert sub.sum() > 50, r


def test_generation_is_fast():
    import time

    t = time.perf_counter()
    generate_scene(11)
    assert time.perf_counter() - t < 2.0


@pytest.mark.parametrize("bad", [-1, 1.5, "0", None, True])
def test_bad_seed(bad):
    with pytest.raises(SceneError, match="seed"):
        generate_scene(bad)


def test_occupancy_grid_marks_walls_and_keeps_rooms_free():
    d = generate_scene(0).description
    g = occupancy_grid(d, 0.05)
    walls = [b for b in d.boxes if b.name == "wall"]
    for b in walls[:10]:
        r, c = g.world_to_cell(b.center[0], b.center[1])
        assert g.occupied[r, c]
    assert g.occupied[0, 0]  # outside the apartment
    assert 0.3 < (~g.occupied).mean() < 0.9
    assert g.clearance.max() > 0.8


def test_textures_deterministic_and_valid():
    for k in KINDS:
        spec = TextureSpec(k, 5, ((200, 10, 10), (10, 200, 10)), 1.0)
        a, b = render_texture(spec), render_texture(spec)
        assert a.dtype == np.uint8 and a.shape == (128, 128, 3)
        assert np.array_equal(a, b)
    with pytest.raises(ValueError, match="unknown texture kind"):
        render_texture(TextureSpec("nope", 0))


def test_clearance_gradient_points_away_from_the_nearest_obstacle():
    from pignav_demo.scene import OccupancyGrid

    occ = np.zeros((40, 40), bool)
    occ[:, :5] = True  # a wall along the west edge (x < 0.25 m)
    grid = OccupancyGrid(occ, 0.05, (0.0, 0.0))
    g = grid.clearance_gradient(0.6, 1.0)
    assert g[0] > 0 and abs(g[1]) < 1e-6  # east, away from the wall
    assert np.allclose(grid.clearance_gradient(1.5, 1.0)[1], 0.0)

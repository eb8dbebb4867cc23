"""Fixtures shared across test folders (the simulated world is imported only by the tests that use it)."""

import pytest


@pytest.fixture(scope="module")
def world():
    """The demo apartment (scene 0) with a 32 px camera, one per test module."""
    from pignav_demo.robot import World

    w = World(0, image_size=32)
    yield w
    w.close()


@pytest.fixture(scope="module")
def planner(world):
    from pignav_demo.expert import Planner

    return Planner(world.grid)

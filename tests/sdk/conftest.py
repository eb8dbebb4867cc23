"""Shared fixtures of the SDK tests: tiny configs, policies whose outputs depend on their inputs, images.

Helpers are handed out as fixtures (not imported from this file), so that the tests work under any
pytest import mode and next to other test folders' conftest.py files.
"""

import math

import numpy as np
import pytest
import torch

from pignav_sdk import PigNavConfig, Policy

#: A model small enough that a forward pass takes milliseconds on CPU.
TINY = dict(size="custom", width=32, depth=2, num_heads=2, image_size=32, patch_size=8, head_hidden=32)


def tiny_config(**changes) -> PigNavConfig:
    return PigNavConfig(**{**TINY, **changes})


def make_lively(model: torch.nn.Module, seed: int = 0) -> torch.nn.Module:
    """Re-initialise `model` so that its outputs are O(1) and clearly depend on both images.

    A freshly initialised PIG-Nav predicts poses of ~1e-4 normalised units (std 0.02 weights), which
    would make "the outputs are equal" tests pass for the wrong reasons. Weights of std 1/sqrt(fan_in)
    and unit-scale embeddings behave more like a trained network.
    """
    gen = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for name, p in model.named_parameters():
            if name.endswith("gamma"):
                continue
            if p.ndim >= 2 and "embed" not in name and "token" not in name:
                fan_in = p[0].numel()
                p.copy_(torch.randn(p.shape, generator=gen) / math.sqrt(fan_in))
            elif "embed" in name or "token" in name:
                p.copy_(torch.randn(p.shape, generator=gen) * 0.5)
            elif name.endswith("bias"):
                p.copy_(torch.randn(p.shape, generator=gen) * 0.1)
        for m in model.modules():  # a pair model's stem: running statistics that are not the identity
            if isinstance(m, torch.nn.BatchNorm2d):
                m.running_mean.copy_(torch.rand(m.running_mean.shape, generator=gen) - 0.5)
                m.running_var.copy_(torch.rand(m.running_var.shape, generator=gen) * 1.5 + 0.5)
    return model


def lively_policy(**changes) -> Policy:
    policy = Policy.from_config(tiny_config(**changes), seed=0)
    make_lively(policy.model)
    return policy


def random_image(seed: int, h: int = 48, w: int = 64) -> np.ndarray:
    """A smooth-ish random RGB uint8 image (blocky noise, so that resizing keeps its structure)."""
    rng = np.random.default_rng(seed)
    small = rng.integers(0, 256, (max(h // 8, 1), max(w // 8, 1), 3), dtype=np.uint8)
    return np.ascontiguousarray(np.kron(small, np.ones((8, 8, 1), np.uint8))[:h, :w])


@pytest.fixture(name="tiny_config")
def tiny_config_fixture():
    """Factory: ``tiny_config(**changes)`` -> a tiny PigNavConfig."""
    return tiny_config


@pytest.fixture(name="lively_policy")
def lively_policy_fixture():
    """Factory: ``lively_policy(**config_changes)`` -> a tiny Policy with O(1), input-dependent outputs."""
    return lively_policy


@pytest.fixture(name="make_lively")
def make_lively_fixture():
    return make_lively


@pytest.fixture(name="random_image")
def random_image_fixture():
    """Factory: ``random_image(seed, h=48, w=64)`` -> RGB uint8 H x W x 3."""
    return random_image


@pytest.fixture(scope="module")
def policy() -> Policy:
    """A lively tiny policy (module-scoped: tests must not change its weights)."""
    return lively_policy()


@pytest.fixture
def obs() -> np.ndarray:
    return random_image(1)


@pytest.fixture
def goal() -> np.ndarray:
    return random_image(2)

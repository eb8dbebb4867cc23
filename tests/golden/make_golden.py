"""Record golden outputs of every bundled checkpoint: ``python tests/golden/make_golden.py``.

Run it after (re)bundling a checkpoint and commit the ``<name>.npz`` it writes. The tests then check that
loading the checkpoint by name (editable and non-editable installs) reproduces these outputs, so silent
drift in preprocessing, modeling or loading is caught.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent


def golden_inputs() -> tuple[np.ndarray, np.ndarray]:
    """Two deterministic 120 x 160 RGB uint8 images (not square: the centre crop is exercised too)."""
    rng = np.random.default_rng(1234)
    y, x = np.mgrid[0:120, 0:160]
    obs = np.stack([x * 1.5, y * 2.0, (x + y) % 256], -1) + rng.integers(0, 40, (120, 160, 3))
    goal = np.stack([255 - x * 1.5, (x * y) % 256, y * 2.0], -1) + rng.integers(0, 40, (120, 160, 3))
    return np.clip(obs, 0, 255).astype(np.uint8), np.clip(goal, 0, 255).astype(np.uint8)


def outputs(policy, obs, goal) -> dict[str, np.ndarray]:
    out = policy.step(obs, goal)
    return {"waypoints": out.waypoints, "relative_pose": out.relative_pose,
            "distance": np.float32(out.distance), "global_path": out.global_path}


def main() -> None:
    from pignav_sdk import Policy, list_pretrained

    obs, goal = golden_inputs()
    for name in list_pretrained():
        policy = Policy.from_pretrained(name)
        np.savez(HERE / f"{name}.npz", obs=obs, goal=goal, sha256=policy.provenance["sha256"],
                 **outputs(policy, obs, goal))
        print("wrote", HERE / f"{name}.npz")


if __name__ == "__main__":
    main()

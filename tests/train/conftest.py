import json
import pickle

import cv2
import numpy as np
import pytest


def write_gnm_dataset(root, num_traj=6, length=30, spacing=0.25, size=40, seed=0):
    """A small GNM-layout dataset: straight-then-turning trajectories with coloured noise frames."""
    rng = np.random.default_rng(seed)
    root.mkdir(parents=True, exist_ok=True)
    for k in range(num_traj):
        folder = root / f"traj_{k:03d}"
        folder.mkdir()
        yaw = np.cumsum(rng.normal(0, 0.1, length)) + rng.uniform(-np.pi, np.pi)
        steps = np.stack([np.cos(yaw), np.sin(yaw)], 1) * spacing
        pos = np.cumsum(steps, 0) + rng.uniform(-5, 5, 2)
        with open(folder / "traj_data.pkl", "wb") as f:
            pickle.dump({"position": pos.astype(np.float64), "yaw": yaw.astype(np.float64)}, f)
        for i in range(length):
            img = np.full((size, size + 8, 3), (k * 40) % 255, np.uint8)
            img[:, :, 1] = (i * 8) % 255
            img += rng.integers(0, 30, img.shape, dtype=np.uint8)
            cv2.imwrite(str(folder / f"{i}.jpg"), img)
    (root / "dataset.json").write_text(json.dumps({"metric_waypoint_spacing": spacing}))
    return root


@pytest.fixture
def gnm_dataset(tmp_path):
    return write_gnm_dataset(tmp_path / "data")


@pytest.fixture
def make_gnm_dataset():
    """Factory: ``make_gnm_dataset(root, **options)`` -> `write_gnm_dataset`'s folder."""
    return write_gnm_dataset

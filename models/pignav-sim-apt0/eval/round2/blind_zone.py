"""Session 15: which contacts with the robot's outline its camera can see (plain geometry, no simulation).

    python models/pignav-sim-apt0/eval/round2/blind_zone.py

For a point where an obstacle touches the robot's circular outline (radius `ROBOT_RADIUS`) at bearing b from
its heading, the camera (`CameraConfig.forward_m` ahead of the centre, `hfov_deg` wide) sees it if the point
lies ahead of the camera within half the field of view. Prints the largest such bearing (whole degrees) for the
demo's camera and for a wider one, one at the centre and one at the back edge (session 17). Height is ignored
(walls reach the camera's height).
"""

from __future__ import annotations

import numpy as np
from pignav_demo.diagnose import contact_visible
from pignav_demo.robot import CameraConfig
from pignav_demo.scene import ROBOT_RADIUS


def widest_visible_contact_deg(forward_m: float, hfov_deg: float) -> int | None:
    bearings = np.arange(181)
    seen = bearings[contact_visible(np.radians(bearings), forward_m, hfov_deg / 2)]
    return int(seen.max()) if len(seen) else None


if __name__ == "__main__":
    cam = CameraConfig()
    print(f"robot radius {ROBOT_RADIUS} m")
    for label, fwd, fov in [("demo camera", cam.forward_m, cam.hfov_deg), ("120 deg, same place", cam.forward_m, 120),
                            ("90 deg at the centre", 0.0, 90), ("120 deg at the centre", 0.0, 120),
                            ("120 deg at the back edge", -0.35, 120)]:  # fmt: skip  (session 17's "rear")
        print(f"{label:24s} forward {fwd:.2f} m, {fov:.0f} deg: contacts visible up to "
              f"{widest_visible_contact_deg(fwd, fov)} deg off the heading")

"""PyBullet world and web demo for pignav-sdk (installed as ``pignav_demo``)."""

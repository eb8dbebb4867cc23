import json

from pignav_demo.model_card import STANDARD_CAMERA, camera_text, main, model_section, training_section


def _meta(**tc):
    return {"provenance": {"init": "models/x", "global_step": 10, "wall_time_s": 120.0,
                           "train_config": {"data": ["data/a"], "batch_size": 8, "lr": 1e-3, "max_goal_frames": 16,
                                            **tc}}}


def test_training_section_states_the_recipe():
    text = training_section(_meta(waypoint_weights=[31.0, 8.5, 1.0], negative_prob=0.2, negative_min_distance=3.0,
                                  negative_max_distance=8.0))
    assert "`models/x`" in text and "10 x batch 8" in text and "2.0 min" in text
    assert "--waypoint-weights`): 31, 8.5, 1" in text
    assert "20% of the samples" in text and "capped at 8.0 m" in text
    plain = training_section(_meta())
    assert "waypoint" not in plain and "negatives" not in plain and "all 1 (the paper)" in plain


def test_card_from_bundled_checkpoint_and_eval(tmp_path, capsys):
    ev = tmp_path / "eval.json"
    ev.write_text(json.dumps({"config": {"scene": 0, "seed": 0, "episodes_per_level": 2, "max_steps": 100,
                                         "image_size": 96},
                              "levels": {"easy": {"sr": 0.5, "spl": 0.4, "episodes": 2, "collisions": 3,
                                                  "mean_steps": 50.0}}}))
    assert main(["--checkpoint", "models/pignav-sim-apt0", "--eval", str(ev)]) == 0
    out = capsys.readouterr().out
    assert "| easy | 2 | 0.50 | 0.40 | 3 | 50.0 |" in out and "sha256" in out


def test_card_names_the_camera_the_checkpoint_was_trained_through():
    rear = {"hfov_deg": 120.0, "forward_m": -0.35, "height_m": 0.55}
    assert camera_text(rear) == "120 deg field of view, 0.35 m behind the robot's centre, 0.55 m up, level"
    assert "0.2 m ahead" in camera_text({"hfov_deg": 90.0, "forward_m": 0.2, "height_m": 0.55})
    assert camera_text(None) == ("the standard robot camera (not recorded): 90 deg field of view, 0.2 m ahead of "
                                 "the robot's centre, 0.55 m up, level")
    from pignav_demo.robot import CameraConfig

    assert STANDARD_CAMERA == CameraConfig().mount()
    assert camera_text({"fov": 90}) == 'recorded, but not as hfov_deg / forward_m / height_m: {"fov": 90}'
    meta = {"config": {"fusion": "early", "width": 8, "depth": 1, "num_heads": 1, "image_size": 64, "patch_size": 8,
                       "heads": ["waypoints"], "num_waypoints": 10, "metric_waypoint_spacing": 0.25},
            "weights": {"num_parameters": 1, "sha256": "x"}, "provenance": {"camera": rear}}
    row = "| camera it was trained through | 120 deg field of view, 0.35 m behind the robot's centre"
    assert row in model_section(meta)

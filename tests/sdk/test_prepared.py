"""`Policy.prepare` / `PreparedImages`: images preprocessed once give exactly the outputs of raw frames."""

import numpy as np
import pytest

from pignav_sdk import InvalidInputError, PreparedImages, TopoMap, TopoNavigator


def _same(a, b):
    for field in ("waypoints", "relative_pose", "distance", "global_path"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field))


def test_prepared_inputs_give_the_raw_outputs(policy, obs, random_image):
    goals = [random_image(10 + k) for k in range(5)]
    prep_goals, prep_obs = policy.prepare(goals), policy.prepare(obs)
    assert len(prep_goals) == 5 and prep_goals.batched and not prep_obs.batched
    _same(policy.step_batch(obs, goals), policy.step_batch(obs, prep_goals))
    _same(policy.step_batch(obs, goals), policy.step_batch(prep_obs, prep_goals))
    _same(policy.step(obs, goals[3]), policy.step(prep_obs, prep_goals[3]))
    _same(policy.step_batch(obs, goals[1:4]), policy.step_batch(obs, prep_goals[1:4]))
    _same(policy.step_batch(obs, [goals[4], goals[0]]), policy.step_batch(obs, prep_goals[[4, 0]]))
    joined = PreparedImages.concat([prep_goals[[2]], prep_goals[0]])
    _same(policy.step_batch(obs, [goals[2], goals[0]]), policy.step_batch(obs, joined))


def test_prepared_inputs_refuse_misuse(policy, lively_policy, obs, random_image):
    prep = policy.prepare([random_image(3), random_image(4)])
    with pytest.raises(InvalidInputError, match="step_batch"):  # a batch is still a batch for step()
        policy.step(obs, prep)
    other = lively_policy(image_size=48)
    with pytest.raises(InvalidInputError, match=r"48 px.*policy.prepare"):
        other.step(obs, prep[0])
    with pytest.raises(IndexError, match="out of range"):
        prep[2]
    with pytest.raises(IndexError, match="empty"):
        prep[1:1]
    with pytest.raises(InvalidInputError, match=r"goal\[1\].*PreparedImages.concat"):
        policy.step_batch(obs, [random_image(5), prep[0]])
    with pytest.raises(InvalidInputError, match="different model inputs"):
        PreparedImages.concat([prep, other.prepare(obs)])


class _RawOnly:
    """A step_batch-only policy (no prepare): the navigator must hand it raw frames."""

    def __init__(self, policy):
        self.policy, self.calls = policy, 0

    def step_batch(self, obs, goals):
        assert not isinstance(obs, PreparedImages) and not isinstance(goals, PreparedImages)
        self.calls += 1
        return self.policy.step_batch(obs, goals)


def test_navigator_and_map_scoring_match_with_and_without_prepare(policy, random_image):
    frames = [random_image(20 + k) for k in range(6)]
    poses = np.array([[0.5 * k, 0.0, 0.0] for k in range(6)])
    raw = _RawOnly(policy)
    a, b = TopoMap.build(frames, poses, policy=policy), TopoMap.build(frames, poses, policy=raw)
    assert raw.calls > 0
    assert a.to_dict()["edges"] == b.to_dict()["edges"]
    nav_a, nav_b = TopoNavigator(policy, a), TopoNavigator(raw, a)
    assert nav_a.set_goal(frames[5]) == nav_b.set_goal(frames[5])
    for k in (0, 1, 2):
        out_a, out_b = nav_a.step(frames[k]), nav_b.step(frames[k])
        np.testing.assert_array_equal(out_a.waypoints, out_b.waypoints)
        assert out_a.state.current_node == out_b.state.current_node

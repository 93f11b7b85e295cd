import gymnasium as gym
import numpy as np
import pytest

import sb3_skilltree  # noqa: F401
from sb3_skilltree.common import bootstrap as common_bootstrap
from sb3_skilltree.evaluation import EpisodeStats, bootstrap_ci, evaluate, format_summary_table, rollout, summarize


def test_rollout_sums_rewards_and_reads_metrics():
    env = gym.make("SkillTree/CheetahBox-v0", max_episode_steps=30)
    rewards = []
    stats = rollout(env, lambda obs: np.zeros(6, dtype=np.float32), seed=0, record_x=True, on_step=lambda i: rewards.append(i))
    assert stats.length == 30 and len(stats.x_positions) == 30 and len(rewards) == 30
    assert stats.obstacles_cleared == 0 and not stats.success and not stats.flipped
    again = rollout(env, lambda obs: np.zeros(6, dtype=np.float32), seed=0)
    assert again.episode_return == stats.episode_return


def test_evaluate_uses_consecutive_seeds():
    env = gym.make("SkillTree/CheetahSteps-v0", max_episode_steps=5)
    assert [s.length for s in evaluate(env, lambda obs: np.zeros(6, dtype=np.float32), episodes=3)] == [5, 5, 5]
    with pytest.raises(ValueError, match="episodes must be an integer >= 1, got 0"):
        evaluate(env, lambda obs: np.zeros(6), episodes=0)
    with pytest.raises(TypeError, match="episodes must be an integer"):
        evaluate(env, lambda obs: np.zeros(6), episodes=2.0)


def test_evaluate_resets_each_episode_and_measures_the_section():
    env = gym.make("SkillTree/CheetahWalk-v0", max_episode_steps=20)
    resets: list[int] = []
    stats = evaluate(env, lambda obs: np.zeros(6, dtype=np.float32), 3, on_episode_start=lambda: resets.append(1))
    assert len(resets) == 3
    # A section covering every x the torso can reach: the section is the whole episode.
    whole = evaluate(env, lambda obs: np.zeros(6, dtype=np.float32), 3, section=(-100.0, 100.0))
    for a, b in zip(stats, whole, strict=True):
        assert b.section_steps == 20 and b.section_return == pytest.approx(a.episode_return)
        assert b.section_reward_per_step == pytest.approx(a.episode_return / 20)
    # A section ahead of the cheetah: never reached, so 0 steps and 0 reward per step.
    far = evaluate(env, lambda obs: np.zeros(6, dtype=np.float32), 1, section=(50.0, 60.0))[0]
    assert far.section_steps == 0 and far.section_reward_per_step == 0.0


def test_bootstrap_ci_is_the_common_one():
    # the one bootstrap lives in common/bootstrap.py (tests/test_common_bootstrap.py); evaluation re-exports it
    assert bootstrap_ci is common_bootstrap.bootstrap_ci


def test_summary_table():
    stats = [
        EpisodeStats(
            10.0, 4, True, False, 100, tall_boxes=2, tall_boxes_cleared=2, low_boxes=2, low_boxes_cleared=2, distance=40
        ),
        EpisodeStats(
            0.0, 1, False, True, 50, tall_boxes=2, tall_boxes_cleared=0, low_boxes=2, low_boxes_cleared=1, distance=10
        ),
    ]
    summary = summarize(stats)
    assert summary["success"][0] == 0.5 and summary["flips"][0] == 0.5 and summary["return"][0] == 5.0
    assert summary["tall boxes cleared"][0] == 0.5 and summary["low boxes cleared"][0] == 0.75
    assert summary["flips per 100 m"][0] == pytest.approx(2.0)  # one flip in 50 m
    assert summary["steps to finish"] == (100.0, 100.0, 100.0)  # the one success
    table = format_summary_table({"tree": summary}, episodes=2)
    assert "| tree | 0.50 [" in table and "(2 layouts)" in table
    flat = summarize([EpisodeStats(1.0, 0, False, False, 10)])  # no boxes, no success: those figures are dashes
    assert "| walk | 0.00 [0.00, 0.00] | - | - | 0.00 [0.00, 0.00] | - | - | 1.0 [1.0, 1.0] |" in format_summary_table(
        {"walk": flat}, 1
    )


def test_rollout_counts_tall_and_low_boxes_and_the_distance():
    env = gym.make("SkillTree/CheetahSteps-v1")
    episode = rollout(env, lambda obs: np.zeros(6, dtype=np.float32), seed=3)
    heights = env.unwrapped.obstacle_heights
    assert (episode.tall_boxes, episode.low_boxes) == (sum(h >= 0.4 for h in heights), sum(h < 0.4 for h in heights)) == (2, 2)
    assert episode.tall_boxes_cleared == episode.low_boxes_cleared == 0  # standing still clears nothing
    assert abs(episode.distance) < 1.0
    flat = rollout(gym.make("SkillTree/CheetahWalk-v0"), lambda obs: np.ones(6, dtype=np.float32), seed=3)
    assert (flat.tall_boxes, flat.low_boxes, flat.tall_boxes_cleared) == (0, 0, 0)  # no obstacles, nothing to count

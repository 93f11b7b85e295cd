"""benchmarks/time_by_region.py: the parts of the course, and steps and metres counted per part."""

import gymnasium as gym
import numpy as np
import pytest

from sb3_skilltree.envs.course import NOSE_OFFSET, TORSO_HALF_LENGTH
from tests.benchmark_helpers import BENCHMARKS, load_benchmark


@pytest.fixture
def benchmark(monkeypatch):
    monkeypatch.syspath_prepend(str(BENCHMARKS))  # it imports hand_over_gates beside it, as a script does
    return load_benchmark("time_by_region")


#: The hand-over rule's distances, as ``measure`` and ``part_of`` read them from the command line.
ARGS = type("Args", (), {"min_height": 0.4, "distance": 3.5, "hand_back_past": 1.5})()


def at(course, x: float, pitch: float | None = None) -> None:
    qpos = course.data.qpos.copy()
    qpos[0] = x
    if pitch is not None:
        qpos[2] = pitch
    course.set_state(qpos, course.data.qvel.copy())


def test_every_part_of_the_course_is_named(benchmark):
    env = gym.make("SkillTree/CheetahSteps-v1")
    env.reset(seed=10_000)
    course = env.unwrapped
    obstacles = list(zip(course.obstacles, course.obstacle_heights, strict=True))
    first = obstacles[0][0]
    tall = [o for o, h in obstacles if h >= 0.4][-1]  # the last tall box: no other tall box after it
    low = next(o for o, h in obstacles if h < 0.4)

    def part(x: float) -> str:
        at(course, x)
        return benchmark.part_of(course, 0.4, 3.5, 1.5)

    assert part(first.x - 3.6 - NOSE_OFFSET) == "run-in"
    assert part(tall.x - 3.4 - NOSE_OFFSET) == "tall box" and part(tall.end + 1.4 + TORSO_HALF_LENGTH) == "tall box"
    assert part(tall.end + 2.0 + TORSO_HALF_LENGTH) == "after tall"
    assert part(low.x - 0.5 - NOSE_OFFSET) in ("low box", "tall box", "after tall")  # a low box may lie in a tall one's
    finish = max(o.end for o, _ in obstacles) + 4.5 + TORSO_HALF_LENGTH
    assert part(finish) == "flat"


def test_measure_counts_every_step_and_each_ending(benchmark):
    env = gym.make("SkillTree/CheetahSteps-v1")
    still = (lambda obs, course: np.zeros(6), lambda: None, lambda obs, info: None)
    figures = benchmark.measure(env, still, range(10_000, 10_002), ARGS)
    assert figures["episodes"] == 2 and sum(figures["ends"].values()) == 2 and figures["ends"]["out of time"] == 2
    assert sum(figures["steps"].values()) == 2 * env.spec.max_episode_steps
    assert set(figures["steps"]) <= set(benchmark.PARTS)
    rows = benchmark.format_rows("still", figures)
    assert len(rows) == len(benchmark.PARTS) and rows[0].startswith("| still | run-in | ")
    # standing still, each episode stops the whole course short of its finish line
    assert len(figures["short"]) == 2 and all(distance > 20.0 for distance in figures["short"])
    assert benchmark.format_ends("still", figures).startswith("still: 0 success, 2 out of time, 0 flipped (out of time ")
    assert not figures["flipped_in"] and "flipped in" not in benchmark.format_ends("still", figures)


def test_a_flip_is_put_in_the_part_it_happened_in(benchmark):
    env = gym.make("SkillTree/CheetahSteps-v1")

    def upside_down(obs, course):  # turn the cheetah over on its first step, in the run-in
        at(course, float(course.data.qpos[0]), pitch=np.pi)
        return np.zeros(6)

    figures = benchmark.measure(env, (upside_down, lambda: None, lambda obs, info: None), range(10_000, 10_001), ARGS)
    assert figures["ends"]["flipped"] == 1 and figures["flipped_in"] == {"run-in": 1}
    assert benchmark.format_ends("flip", figures) == "flip: 0 success, 0 out of time, 1 flipped; flipped in: run-in 1"


def test_an_unknown_controller_is_named(benchmark):
    with pytest.raises(FileNotFoundError, match="no shipped skill 'nope'"):
        benchmark.controller_of("nope", None, None, None)
    with pytest.raises(FileNotFoundError, match=r"no skill file 'missing/x\.skill\.pt'"):
        benchmark.controller_of("missing/x.skill.pt", None, None, None)

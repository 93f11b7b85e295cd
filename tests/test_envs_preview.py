import numpy as np

from sb3_skilltree.__main__ import main
from sb3_skilltree.envs import COURSE_IDS
from sb3_skilltree.envs.preview import course_facts, format_course_table, render_overview
from tests.course_helpers import needs_gl


def test_course_table_lists_every_obstacle():
    facts = [course_facts(env_id) for env_id in COURSE_IDS]
    table = format_course_table(facts)
    for env_id in COURSE_IDS:
        assert env_id in table
    steps = course_facts("SkillTree/CheetahSteps-v0", seed=4)
    assert len(steps["obstacles"]) == 3 and all(o["drawn_per_episode"] for o in steps["obstacles"])
    assert steps["obstacles"] != course_facts("SkillTree/CheetahSteps-v0", seed=5)["obstacles"]
    box = course_facts("SkillTree/CheetahBox-v0", box_height=0.4, box_x=2.0)["obstacles"][0]
    assert (box["kind"], box["x"], box["height"]) == ("box", 2.0, 0.4)


@needs_gl
def test_rgb_array_render_follows_the_cheetah():
    import gymnasium as gym

    env = gym.make("SkillTree/CheetahBox-v0", render_mode="rgb_array", width=160, height=120)
    env.reset(seed=0)
    first = env.render()
    assert first.shape == (120, 160, 3) and first.dtype == np.uint8
    assert _cheetah_pixels(first) > 20
    course = env.unwrapped
    qpos = course.data.qpos.copy()
    qpos[0] = 30.0  # far along the course: the tracking camera keeps the cheetah in view
    course.set_state(qpos, course.data.qvel.copy())
    assert _cheetah_pixels(env.render()) > 20
    env.close()


def _cheetah_pixels(image: np.ndarray) -> int:
    """Pixels of the cheetah's tan colour (red > green > blue), absent from the floor, sky and obstacles."""
    r, g, b = (image[..., i].astype(int) for i in range(3))
    return int(np.sum((r > g + 20) & (g > b + 20)))


@needs_gl
def test_overview_png_and_cli(tmp_path, capsys):
    path = render_overview("SkillTree/CheetahSteps-v0", tmp_path / "steps.png", width=200, height=80)
    assert path.stat().st_size > 1000
    assert main(["courses", "--out", str(tmp_path / "all")]) == 0
    assert sorted(p.name for p in (tmp_path / "all").iterdir()) == sorted(f"{i.split('/')[1]}.png" for i in COURSE_IDS)
    assert "SkillTree/CheetahSteps-v0" in capsys.readouterr().out

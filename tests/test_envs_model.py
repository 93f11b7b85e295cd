import os
import warnings

import gymnasium
import mujoco
import pytest

import sb3_skilltree  # noqa: F401  (registers SkillTree/*)
from sb3_skilltree.envs.model import (
    TRACKING_CAMERA,
    MuJoCoWarning,
    camera_kwargs,
    compile_model,
    course_mjcf,
    mujoco_warnings_to_python,
)
from sb3_skilltree.envs.obstacles import BoxObstacle, SlopeObstacle

CHEETAH = os.path.join(os.path.dirname(gymnasium.__file__), "envs", "mujoco", "assets", "half_cheetah.xml")


def test_course_mjcf_adds_the_camera_and_one_static_course_body():
    flat = course_mjcf(CHEETAH, ())
    assert TRACKING_CAMERA["name"] in [c.get("name") for c in flat.findall(".//body[@name='torso']/camera")]
    assert flat.find(".//body[@name='course']") is None
    course = course_mjcf(CHEETAH, (BoxObstacle(3.0, 0.2), SlopeObstacle(8.0, 10.0)))
    geoms = course.findall("worldbody/body[@name='course']/geom")
    assert {g.get("name").split("_")[1] for g in geoms} == {"0", "1"}  # a box and a slope (ramp and top)


def test_compile_model_sizes_the_offscreen_buffer():
    model, data = compile_model(course_mjcf(CHEETAH, (BoxObstacle(3.0, 0.2),)), 4000, 3000)
    assert (model.vis.global_.offwidth, model.vis.global_.offheight) == (4000, 3000)
    assert data.qpos.shape == (9,)


def test_an_mjcf_without_a_torso_is_refused(tmp_path):
    path = tmp_path / "empty.xml"
    path.write_text("<mujoco><worldbody/></mujoco>")
    with pytest.raises(ValueError, match="no <worldbody> with a body named 'torso'"):
        course_mjcf(str(path), ())


def test_camera_kwargs_default_to_the_tracking_camera():
    assert camera_kwargs({"render_mode": "rgb_array"}) == {"render_mode": "rgb_array", "camera_name": "course_track"}
    assert camera_kwargs({"camera_id": -1}) == {"camera_id": -1}
    assert camera_kwargs({"camera_name": "track"}) == {"camera_name": "track"}


@pytest.mark.parametrize("env_id", sorted(i for i in gymnasium.registry if i.startswith("SkillTree/")))
def test_building_and_stepping_a_course_is_quiet(env_id, tmp_path, monkeypatch, capfd):
    monkeypatch.chdir(tmp_path)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        env = gymnasium.make(env_id)
        env.reset(seed=0)
        for _ in range(3):
            env.step(env.action_space.sample())
        env.close()
    out, err = capfd.readouterr()
    assert "settotalmass" not in out + err and "WARNING" not in out + err
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()
    assert [w for w in caught if issubclass(w.category, MuJoCoWarning)] == []


def test_other_mujoco_warnings_become_python_warnings_and_the_handler_is_restored():
    seen: list[str] = []
    mujoco.set_mju_user_warning(seen.append)
    try:
        with pytest.warns(MuJoCoWarning, match="MuJoCo: something the user should know"):
            with mujoco_warnings_to_python():
                handler = mujoco.get_mju_user_warning()
                handler("compiler attribute 'settotalmass' is deprecated and will be removed")  # the asset's: dropped
                handler("something the user should know")
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            with mujoco_warnings_to_python():
                mujoco.get_mju_user_warning()("compiler attribute 'settotalmass' is deprecated")
        assert caught == []
        mujoco.get_mju_user_warning()("after the block")
        assert seen == ["after the block"]
    finally:
        mujoco.set_mju_user_warning(None)

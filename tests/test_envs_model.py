import os

import gymnasium
import pytest

from sb3_skilltree.envs.model import TRACKING_CAMERA, camera_kwargs, compile_model, course_mjcf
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

"""The MuJoCo model of a course: the cheetah's MJCF with a tracking camera and the obstacle geoms, compiled."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any
from xml.etree import ElementTree

import mujoco

from sb3_skilltree.envs.obstacles import Obstacle, ShuffledBoxes, layout_geoms, obstacle_geoms

#: The render camera added to the torso: a side view following the cheetah's centre of mass, looking slightly
#: ahead and down so that the next obstacles are in frame. Used unless ``camera_id``/``camera_name`` is given.
TRACKING_CAMERA = {"name": "course_track", "mode": "trackcom", "pos": "1.0 -4.5 0.5", "xyaxes": "1 0 0 0 0.25 1"}
#: HalfCheetah-v5's settings for MuJoCo's free camera (``camera_id=-1``).
FREE_CAMERA_CONFIG: dict[str, float | int] = {"distance": 4.0}


def camera_kwargs(kwargs: dict[str, Any]) -> dict[str, Any]:
    """``MujocoEnv`` kwargs rendering from :data:`TRACKING_CAMERA` unless a camera is named or numbered.

    :param kwargs: the ``MujocoEnv`` kwargs given (``render_mode``, ``camera_id``, ``camera_name``, ...)
    """
    if kwargs.get("camera_id") is None and kwargs.get("camera_name") is None:
        return {**kwargs, "camera_name": TRACKING_CAMERA["name"]}
    return kwargs


def course_mjcf(xml_path: str, obstacles: Sequence[Obstacle], layout: ShuffledBoxes | None = None) -> ElementTree.Element:
    """The cheetah's MJCF with :data:`TRACKING_CAMERA` on the torso and the course's geoms in one static body.

    :param xml_path: the cheetah's MJCF file
    :param obstacles: the course (validated specs)
    :param layout: a per-episode layout: its box geoms (:func:`layout_geoms`) join the course body after ``obstacles``
    :return: the root ``<mujoco>`` element
    :raises ValueError: the file has no ``<worldbody>`` with a body named ``torso``
    """
    root = ElementTree.parse(xml_path).getroot()
    worldbody = root.find("worldbody")
    torso = root.find(".//body[@name='torso']")
    if worldbody is None or torso is None:
        raise ValueError(f"xml_file {xml_path!r} has no <worldbody> with a body named 'torso'")
    ElementTree.SubElement(torso, "camera", TRACKING_CAMERA)
    if obstacles or layout is not None:
        # One static body holds the course: MuJoCo's broadphase then prunes it as a whole (as world-body geoms,
        # which share the infinite floor's bounding box, every obstacle costs a narrowphase check per substep).
        course = ElementTree.SubElement(worldbody, "body", {"name": "course", "pos": "0 0 0"})
        course.extend(obstacle_geoms(obstacles))
        if layout is not None:
            course.extend(layout_geoms(layout))
    return root


def compile_model(root: ElementTree.Element, width: int, height: int) -> tuple[mujoco.MjModel, mujoco.MjData]:
    """Compile an MJCF tree, with an offscreen buffer of at least ``width`` x ``height`` for renders.

    :param root: the root ``<mujoco>`` element
    :param width: render width (pixels)
    :param height: render height (pixels)
    """
    model = mujoco.MjModel.from_xml_string(ElementTree.tostring(root, encoding="unicode"))
    model.vis.global_.offwidth = max(model.vis.global_.offwidth, width)
    model.vis.global_.offheight = max(model.vis.global_.offheight, height)
    return model, mujoco.MjData(model)

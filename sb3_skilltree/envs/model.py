"""The MuJoCo model of a course: the cheetah's MJCF with a tracking camera and the obstacle geoms, compiled.

Fixed obstacles become geoms at their place (:func:`obstacle_geoms`); a :class:`~sb3_skilltree.envs.layout.ShuffledBoxes`
layout's boxes become geoms at its nominal place (:func:`layout_geoms`), which the engine slides at every reset.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from typing import Any
from xml.etree import ElementTree

import mujoco
import numpy as np

from sb3_skilltree.envs.layout import ShuffledBoxes
from sb3_skilltree.envs.obstacles import BoxObstacle, Obstacle

#: The render camera added to the torso: a side view following the cheetah's centre of mass, looking slightly
#: ahead and down so that the next obstacles are in frame. Used unless ``camera_id``/``camera_name`` is given.
TRACKING_CAMERA = {"name": "course_track", "mode": "trackcom", "pos": "1.0 -4.5 0.5", "xyaxes": "1 0 0 0 0.25 1"}
#: Half-width (y) of the obstacle geoms; the cheetah moves in the x-z plane, so this only affects renders.
HALF_WIDTH = 0.5
BOX_RGBA = "0.30 0.45 0.80 1"
SLOPE_RGBA = "0.35 0.65 0.40 1"
#: HalfCheetah-v5's settings for MuJoCo's free camera (``camera_id=-1``).
FREE_CAMERA_CONFIG: dict[str, float | int] = {"distance": 4.0}
#: Beginnings of MuJoCo warnings about the cheetah's MJCF (Gymnasium's asset, kept byte for byte so that the courses
#: stay step-for-step equal to HalfCheetah-v5) that compiling a course drops: they are not the user's to act on.
ASSET_WARNINGS = ("compiler attribute 'settotalmass' is deprecated",)


class MuJoCoWarning(UserWarning):
    """A warning MuJoCo gave while compiling a course model (other than :data:`ASSET_WARNINGS`)."""


@contextmanager
def mujoco_warnings_to_python() -> Iterator[None]:
    """Route MuJoCo's warnings to Python's :mod:`warnings` for the duration of the block.

    MuJoCo's own handler prints each warning to stdout and appends it to ``MUJOCO_LOG.TXT`` in the working directory.
    Inside the block a handler installed with ``mujoco.set_mju_user_warning`` collects them instead; on leaving,
    :data:`ASSET_WARNINGS` are dropped and every other one is issued as a :class:`MuJoCoWarning` (so filters and
    ``-W error`` apply). The previous handler is restored, so other MuJoCo users in the process are unaffected.
    """
    messages: list[str] = []
    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(messages.append)
    try:
        yield
    finally:
        mujoco.set_mju_user_warning(previous)
        for message in messages:
            if not message.startswith(ASSET_WARNINGS):
                warnings.warn(f"MuJoCo: {message}", MuJoCoWarning, stacklevel=3)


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

    MuJoCo's compiler warnings go through :func:`mujoco_warnings_to_python` (no console line, no ``MUJOCO_LOG.TXT``).

    :param root: the root ``<mujoco>`` element
    :param width: render width (pixels)
    :param height: render height (pixels)
    """
    with mujoco_warnings_to_python():
        model = mujoco.MjModel.from_xml_string(ElementTree.tostring(root, encoding="unicode"))
    model.vis.global_.offwidth = max(model.vis.global_.offwidth, width)
    model.vis.global_.offheight = max(model.vis.global_.offheight, height)
    return model, mujoco.MjData(model)


def obstacle_geoms(obstacles: Sequence[Obstacle]) -> list[ElementTree.Element]:
    """MJCF ``<geom>`` elements for the course (``conaffinity="1"`` so that the cheetah collides with them).

    Box ``i`` is named ``obstacle_i``; a slope ``i`` is two geoms, ``obstacle_i_ramp`` and ``obstacle_i_top``.
    A box whose height is drawn per episode is sized for its tallest value and slid down at reset.
    """
    geoms = []
    for i, obstacle in enumerate(obstacles):
        if isinstance(obstacle, BoxObstacle):
            half_z = obstacle.max_height / 2
            geoms.append(
                _geom(
                    f"obstacle_{i}", (obstacle.x + obstacle.length / 2, 0.0, half_z), (obstacle.length / 2, half_z), BOX_RGBA
                )
            )
        else:
            theta = math.radians(obstacle.angle)
            height = obstacle.height
            # A box tilted by -theta about y whose top face runs from (x, 0) up to (x + length, height);
            # it is thick enough to reach the ground everywhere under the face.
            thickness = height * math.cos(theta) + 0.1
            normal = (-math.sin(theta), math.cos(theta))
            center = (obstacle.x + obstacle.length / 2 - normal[0] * thickness / 2, height / 2 - normal[1] * thickness / 2)
            ramp = _geom(
                f"obstacle_{i}_ramp",
                (center[0], 0.0, center[1]),
                (obstacle.length / (2 * math.cos(theta)), thickness / 2),
                SLOPE_RGBA,
            )
            ramp.set("axisangle", f"0 1 0 {-theta:.10f}")
            top = _geom(
                f"obstacle_{i}_top",
                (obstacle.end + obstacle.top_length / 2, 0.0, height / 2),
                (obstacle.top_length / 2, height / 2),
                SLOPE_RGBA,
            )
            geoms += [ramp, top]
    return geoms


def layout_geoms(layout: ShuffledBoxes) -> list[ElementTree.Element]:
    """MJCF ``<geom>`` elements of a :class:`ShuffledBoxes` layout at its :meth:`~ShuffledBoxes.nominal` place.

    Box ``j`` (by box index) is named ``obstacle_j`` and sized for its kind's length and tallest height; the
    engine slides it in x and z at every reset (``model.geom_pos``) and refits the course body's bounding volumes.
    """
    nominal = layout.nominal()
    geoms = []
    for j, kind in enumerate(layout.boxes):
        i = int(np.flatnonzero(nominal.order == j)[0])
        half_z = kind.height_range[1] / 2
        geoms.append(
            _geom(f"obstacle_{j}", (nominal.starts[i] + kind.length / 2, 0.0, half_z), (kind.length / 2, half_z), BOX_RGBA)
        )
    return geoms


def _geom(name: str, pos: tuple[float, float, float], half_xz: tuple[float, float], rgba: str) -> ElementTree.Element:
    return ElementTree.Element(
        "geom",
        {
            "name": name,
            "type": "box",
            "pos": " ".join(f"{v:.10f}" for v in pos),
            "size": f"{half_xz[0]:.10f} {HALF_WIDTH} {half_xz[1]:.10f}",
            "rgba": rgba,
            "conaffinity": "1",
            "contype": "1",
            "condim": "3",
            # Massless: the cheetah's MJCF sets settotalmass="14", which rescales every body's mass, the
            # static course body's included; a massive course would leave a feather-light cheetah.
            "mass": "0",
        },
    )

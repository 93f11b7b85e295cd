"""Watch a skill: one seeded episode on a course, rendered offscreen, written as an MP4 and a GIF.

``python -m sb3_skilltree record-video SKILL_OR_TREE --env ID`` (or :func:`record_video`). For a tree, every frame
names the skill acting at that step (the chain of active children, ``steps_tree > jump``), the step and the torso
position. Needs the ``video`` extra (imageio with its ffmpeg plugin) and an offscreen GL backend (``MUJOCO_GL=egl``
or ``osmesa``); without either the error says which is missing. Files are written beside their final path and
renamed into place, so a failed recording leaves nothing half-written.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from sb3_skilltree.common.checks import check_int
from sb3_skilltree.common.paths import pretrained_skill
from sb3_skilltree.options import Skill, load_skill
from sb3_skilltree.options.hub import is_hub_reference

VIDEO_HINT = "recording needs the video extra: pip install 'sb3-skilltree[video]' (imageio, imageio-ffmpeg)"
GL_HINT = "set MUJOCO_GL=egl (libegl1) or MUJOCO_GL=osmesa (libosmesa6) for offscreen rendering"


@dataclass(frozen=True)
class Recording:
    """What :func:`record_video` wrote and what the episode gave.

    :param mp4: the MP4 file
    :param gif: the GIF file (None: not asked for)
    :param labels: the text on each frame of the MP4 (for a tree, the skills acting at that step first)
    :param info: the ``info`` of the last step (course metrics: ``obstacles_cleared``, ``is_success``, ``flipped``)
    """

    mp4: Path
    gif: Path | None
    labels: list[str]
    info: dict[str, Any]

    @property
    def frames(self) -> int:
        """Frames in the MP4."""
        return len(self.labels)


def resolve_skill(name_or_path: str | Path) -> Skill:
    """A skill file's path, a Hub reference (``hf://<namespace>/<repo>``) or the name of a shipped skill (``walk_v1``),
    loaded.

    :raises FileNotFoundError: neither a file, a Hub skill nor a shipped skill (naming the shipped ones)
    """
    if is_hub_reference(name_or_path):
        return load_skill(name_or_path)
    path = Path(name_or_path)
    if path.is_file():
        return load_skill(path)
    if path.suffix or len(path.parts) > 1:
        raise FileNotFoundError(f"no skill file {str(path)!r}")
    return load_skill(pretrained_skill(str(name_or_path)))


def active_chain(skill: Skill) -> str:
    """The names of ``skill`` and its active descendants, ``"tree > child > grandchild"``."""
    names, node = [skill.name], skill
    while (child := node.active_child) is not None:
        names.append(child.name)
        node = child
    return " > ".join(names)


def _label(frame: np.ndarray, text: str) -> np.ndarray:
    """``frame`` with ``text`` on a dark band across its top."""
    from PIL import Image, ImageDraw  # a dependency of imageio

    image = Image.fromarray(frame)
    draw = ImageDraw.Draw(image)
    height = max(14, frame.shape[0] // 16)
    draw.rectangle((0, 0, frame.shape[1], height + 4), fill=(0, 0, 0))
    draw.text((4, 2), text, fill=(255, 255, 255), font_size=height)
    return np.asarray(image)


def _half(frame: np.ndarray) -> np.ndarray:
    """``frame`` at half its width and height (a GIF stores every pixel of every frame)."""
    from PIL import Image

    image = Image.fromarray(frame)
    return np.asarray(image.resize((max(1, image.width // 2), max(1, image.height // 2)), Image.Resampling.BILINEAR))


def _check_writable(path: Path) -> None:
    if path.exists() and path.is_dir():
        raise IsADirectoryError(f"video path {str(path)!r} is a folder; give a file name ending in .mp4")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise OSError(f"cannot create the folder of video path {str(path)!r}: {error}") from error
    if not os.access(path.parent, os.W_OK):
        raise PermissionError(f"cannot write video path {str(path)!r}: its folder is not writable")


def _write_atomically(path: Path, frames: list[Any], fps: float) -> None:
    import imageio.v2 as imageio

    try:
        handle, temporary = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=path.suffix, dir=path.parent)
    except OSError as error:
        raise OSError(f"cannot write video path {str(path)!r}: {error.strerror or error}") from error
    os.close(handle)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(temporary, 0o666 & ~umask)  # mkstemp's file is private; the video gets the usual permissions
    try:
        if path.suffix == ".mp4":
            imageio.mimsave(temporary, frames, fps=fps, macro_block_size=2)
        else:  # Pillow's GIF writer: duration per frame in milliseconds
            imageio.mimsave(temporary, frames, duration=1000.0 / fps, loop=0)
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise


def record_video(
    skill: Skill,
    env_id: str,
    path: str | Path,
    seed: int = 0,
    max_steps: int = 1000,
    env_kwargs: Mapping[str, Any] | None = None,
    width: int = 480,
    height: int = 360,
    gif: bool = True,
    gif_every: int = 2,
) -> Recording:
    """Run ``skill`` deterministically for one episode of ``env_id`` and write it to ``path`` (and a GIF beside it).

    :param skill: the skill or tree (acting on the raw course observations, as ``Skill.predict`` takes them)
    :param env_id: a registered environment id (``SkillTree/CheetahSteps-v1``)
    :param path: the MP4 to write (``.mp4``); the GIF goes to the same path with ``.gif``
    :param seed: reset seed (decides a course's layout)
    :param max_steps: stop after this many steps even if the episode goes on, >= 1
    :param env_kwargs: kwargs for ``gymnasium.make``
    :param width: frame width (pixels), even, >= 16
    :param height: frame height (pixels), even, >= 16
    :param gif: also write the GIF
    :param gif_every: the GIF keeps every ``gif_every``-th frame, at half size (it is much larger per frame than the
        MP4), >= 1
    :raises ImportError: the video extra is missing
    :raises RuntimeError: no offscreen GL backend
    :raises ValueError: a bad argument (a path not ending in ``.mp4``, an odd size or one below 16)
    :raises OSError: the path cannot be written (nothing is left behind)
    """
    if not isinstance(skill, Skill):
        raise TypeError(f"skill must be a Skill (load one with load_skill), got {type(skill).__name__}")
    path = Path(path)
    if path.suffix != ".mp4":
        raise ValueError(f"video path must end in .mp4, got {str(path)!r}")
    check_int("max_steps", max_steps)
    check_int("gif_every", gif_every)
    for name, value in (("width", width), ("height", height)):
        if check_int(name, value, low=16) % 2:
            raise ValueError(f"{name} must be even (H.264 frames), got {value}")
    try:
        import imageio.v2  # noqa: F401
        import imageio_ffmpeg  # noqa: F401
    except ImportError as error:
        raise ImportError(f"{VIDEO_HINT} ({error})") from error
    if env_id not in gym.registry:
        raise ValueError(f"unknown environment id {env_id!r} (courses: import sb3_skilltree, then SkillTree/...)")
    _check_writable(path)
    os.environ.setdefault("MUJOCO_GL", "egl")
    env = gym.make(env_id, render_mode="rgb_array", width=width, height=height, **dict(env_kwargs or {}))
    try:
        obs, info = env.reset(seed=seed)
        skill.reset()
        skill.observe(obs, info)
        try:
            first = env.render()
        except Exception as error:  # MuJoCo's GL errors come in several types
            raise RuntimeError(f"cannot render {env_id} offscreen ({type(error).__name__}: {error}); {GL_HINT}") from error
        labels = [f"{skill.name}  step 0"]
        frames = [_label(np.asarray(first), labels[0])]
        for step in range(1, max_steps + 1):
            action = skill.predict(obs, deterministic=True)[0]
            acting = active_chain(skill)  # after predict: the skills that chose this action
            obs, _, terminated, truncated, info = env.step(action)
            skill.observe(obs, info)  # a tree's termination conditions
            labels.append(f"{acting}  step {step}" + (f"  x {info['x_position']:.1f} m" if "x_position" in info else ""))
            frames.append(_label(np.asarray(env.render()), labels[-1]))
            if terminated or truncated:
                break
        fps = float(env.metadata.get("render_fps", 20))
    finally:
        env.close()
    _write_atomically(path, frames, fps)
    gif_path = None
    if gif:
        gif_path = path.with_suffix(".gif")
        small = [_half(frame) for frame in frames[::gif_every]]
        _write_atomically(gif_path, small, fps / gif_every)
    return Recording(path, gif_path, labels, dict(info))

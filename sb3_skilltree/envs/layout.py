"""Courses laid out anew at every reset: the :class:`ShuffledBoxes` spec, its draws, and placing them in MuJoCo.

A :class:`ShuffledBoxes` layout is data, like the fixed obstacles of :mod:`sb3_skilltree.envs.obstacles`: kinds of
boxes (:class:`BoxKind`) put in a new random order, spacing and heights at every reset, drawn with the env's seeded
``np_random`` only (:meth:`ShuffledBoxes.draw`, one :class:`LayoutDraw` per episode). The engine's side of it:

* :class:`SlidingLayout` slides the layout's box geoms (compiled once, see
  :func:`~sb3_skilltree.envs.model.layout_geoms`) to an episode's draw, moves the boxes in the terrain profile and
  refits the course body's bounding volumes (:class:`CourseBVH`), without recompiling the model;
* :class:`DrawnHeights` does the same for the boxes of a fixed course whose height is drawn per episode;
* :class:`EpisodeCourse` is one episode's course in course order, fixed or drawn: what ``step()`` reads (extents,
  clearance counters) and what reset ``info`` reports (:meth:`EpisodeCourse.info`).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from sb3_skilltree.common.checks import check_int, check_number, check_range
from sb3_skilltree.envs.obstacles import MAX_HEIGHT, START_CLEARANCE, BoxObstacle, Obstacle
from sb3_skilltree.envs.terrain import TerrainProfile


@dataclass(frozen=True)
class BoxKind:
    """One kind of box in a :class:`ShuffledBoxes` layout: how many, how tall, how long.

    :param name: the kind's name (a Python identifier, e.g. ``"low"``): reset ``info["obstacle_kinds"]`` names
        each box's kind and step ``info[f"{name}_cleared"]`` counts the boxes of this kind cleared
    :param count: number of boxes of this kind, >= 0
    :param height_range: ``(low, high)`` range each box's top (m) is drawn from at every reset,
        0 < low <= high <= ``MAX_HEIGHT``
    :param length: length of each box along x (m), in (0, 100]
    """

    name: str
    count: int
    height_range: tuple[float, float]
    length: float = 1.0

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name.isidentifier():
            raise ValueError(f"box kind name must be a Python identifier such as 'low', got {self.name!r}")
        check_int(f"box kind {self.name!r} count", self.count, low=0)
        object.__setattr__(
            self, "height_range", check_range(f"box kind {self.name!r} height_range", self.height_range, 0.0, MAX_HEIGHT)
        )
        check_number(f"box kind {self.name!r} length", self.length, 0.0, 100.0, low_open=True, high_open=False)


@dataclass(frozen=True, eq=False)
class LayoutDraw:
    """One episode's draw of a :class:`ShuffledBoxes` layout; every array is in course order (sorted by x).

    :param order: index (into :attr:`ShuffledBoxes.boxes`) of each box
    :param starts: x of each box's near face (m)
    :param ends: x of each box's far face (m)
    :param heights: each box's top (m)
    :param finish_x: x of the finish line (m): the last box's far face plus ``finish_distance``
    """

    order: np.ndarray
    starts: np.ndarray
    ends: np.ndarray
    heights: np.ndarray
    finish_x: float


@dataclass(frozen=True)
class ShuffledBoxes:
    """A course of boxes laid out anew at every reset: random order, gaps and heights, from the env's ``np_random``.

    At each reset the boxes (``kinds[0].count`` boxes of the first kind, then the second kind's, ...) are put in a
    uniformly random order; the flat ground between consecutive boxes is drawn from ``gap_range``, the distance
    to the first box from ``first_box`` (when a range), and each box's top from its kind's ``height_range``.
    The finish line is ``finish_distance`` past the last box's far face.

    :param kinds: the box kinds, with distinct names and at least one box in all
    :param gap_range: ``(low, high)`` flat ground (m) between consecutive boxes, 0 < low <= high
    :param first_box: distance (m) from the start (torso centre at reset) to the first box's near face: a number,
        or a ``(low, high)`` range drawn per episode; >= ``START_CLEARANCE``
    :param finish_distance: distance (m) from the last box's far face to the finish line, >= 0
    """

    kinds: tuple[BoxKind, ...]
    gap_range: tuple[float, float] = (3.0, 5.0)
    first_box: float | tuple[float, float] = 3.0
    finish_distance: float = 3.0

    def __post_init__(self) -> None:
        if isinstance(self.kinds, str) or not isinstance(self.kinds, Sequence):
            raise TypeError(f"layout kinds must be a sequence of BoxKind, got {self.kinds!r}")
        object.__setattr__(self, "kinds", tuple(self.kinds))
        for i, kind in enumerate(self.kinds):
            if not isinstance(kind, BoxKind):
                raise TypeError(f"layout kinds[{i}] must be a BoxKind, got {type(kind).__name__}")
        names = [kind.name for kind in self.kinds]
        if len(set(names)) != len(names):
            raise ValueError(f"layout kind names must be distinct, got {names}")
        if not self.boxes:
            raise ValueError(f"a layout needs at least one box, got counts {[kind.count for kind in self.kinds]}")
        object.__setattr__(self, "gap_range", check_range("gap_range", self.gap_range, 0.0, math.inf, high_open=True))
        if isinstance(self.first_box, Sequence):
            first = check_range("first_box", self.first_box, START_CLEARANCE, math.inf, low_open=False, high_open=True)
            object.__setattr__(self, "first_box", first)
        else:
            check_number("first_box", self.first_box, START_CLEARANCE, math.inf)
        check_number("finish_distance", self.finish_distance, 0.0, math.inf)

    @functools.cached_property
    def boxes(self) -> tuple[BoxKind, ...]:
        """The kind of each box, by box index (the kinds' boxes one after the other, in ``kinds`` order)."""
        return tuple(kind for kind in self.kinds for _ in range(kind.count))

    @functools.cached_property
    def _box_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Lowest heights, tallest heights and lengths, by box index (computed once: reset is a warm path)."""
        lows, highs = np.array([kind.height_range for kind in self.boxes], dtype=np.float64).reshape(-1, 2).T
        return lows, highs, np.array([kind.length for kind in self.boxes], dtype=np.float64)

    def nominal(self) -> LayoutDraw:
        """The layout before any reset: boxes in index order, shortest gaps, nearest first box, tallest heights."""
        boxes = self.boxes
        first = self.first_box[0] if isinstance(self.first_box, tuple) else self.first_box
        return self._place(np.arange(len(boxes)), np.full(len(boxes) - 1, self.gap_range[0]), float(first), None)

    def draw(self, rng: np.random.Generator) -> LayoutDraw:
        """Draw an episode's layout: the order, then the gaps, the first box's distance (when a range), the heights.

        :param rng: the env's seeded ``np_random``
        """
        boxes = self.boxes
        order = rng.permutation(len(boxes))
        gaps = rng.uniform(self.gap_range[0], self.gap_range[1], len(boxes) - 1)
        first = rng.uniform(*self.first_box) if isinstance(self.first_box, tuple) else self.first_box
        lows, highs, _ = self._box_arrays
        return self._place(order, gaps, float(first), rng.uniform(lows, highs))

    def _place(self, order: np.ndarray, gaps: np.ndarray, first: float, heights: np.ndarray | None) -> LayoutDraw:
        """Lay the boxes in ``order`` out from ``first`` with ``gaps``; ``heights`` by box index (``None``: tallest)."""
        _, highs, box_lengths = self._box_arrays
        lengths = box_lengths[order]
        starts = first + np.concatenate(([0.0], np.cumsum(lengths[:-1] + gaps)))
        ends = starts + lengths
        tops = highs if heights is None else heights
        return LayoutDraw(order, starts, ends, tops[order], float(ends[-1]) + self.finish_distance)


def layout_obstacles(layout: ShuffledBoxes, draw: LayoutDraw) -> tuple[BoxObstacle, ...]:
    """The box specs of a layout's draw, in course order (``height=None``: drawn per episode)."""
    boxes = layout.boxes
    return tuple(
        BoxObstacle(start, None, boxes[j].length, boxes[j].height_range)
        for start, j in zip(draw.starts.tolist(), draw.order.tolist(), strict=True)
    )


class EpisodeCourse:
    """One episode's course, every list in course order (sorted by x): what ``step()`` reads and reset ``info`` reports.

    Build it with :meth:`of_obstacles` (a fixed course, or a layout before its first draw) or :meth:`of_draw`.

    :param starts: each obstacle's near face (m)
    :param ends: each obstacle's far end (m): a box's far face, a slope's top; cleared once the torso passed it
    :param lengths: each obstacle's length (m, a slope's ramp)
    :param heights: each obstacle's top (m); the engine sets the tops of boxes drawn per episode at reset
    :param kinds: ``"box"``/``"slope"``, or a layout's kind names
    :param finish_x: the finish line (m), or ``None``
    :param obstacles: the obstacle specs, or ``None`` to build them from ``layout`` and ``draw`` when asked
    :param layout: the layout ``draw`` is of (with ``obstacles=None``)
    :param draw: the layout's draw (with ``obstacles=None``)
    """

    def __init__(
        self,
        starts: list[float],
        ends: list[float],
        lengths: list[float],
        heights: list[float],
        kinds: list[str],
        finish_x: float | None,
        obstacles: tuple[Obstacle, ...] | None,
        layout: ShuffledBoxes | None = None,
        draw: LayoutDraw | None = None,
    ) -> None:
        self.starts = starts
        self.ends = ends
        self.lengths = lengths
        self.heights = heights
        self.kinds = kinds
        self.finish_x = finish_x
        #: step ``info`` key counting the obstacle's kind cleared (a layout's ``{name}_cleared``), by obstacle; empty
        #: without a layout
        self.cleared_keys: list[str] = []
        #: the per-kind counters of the step ``info`` (``{name}_cleared`` -> boxes of that kind cleared)
        self.kind_cleared: dict[str, int] = {}
        self._obstacles = obstacles
        self._layout = layout
        self._draw = draw

    @classmethod
    def of_obstacles(
        cls, obstacles: tuple[Obstacle, ...], finish_x: float | None, layout: ShuffledBoxes | None = None
    ) -> EpisodeCourse:
        """A course of (validated, sorted) obstacle specs; with ``layout``, its obstacles, named by its kinds.

        :param obstacles: the course's specs, sorted by x
        :param finish_x: the finish line (m), or ``None``
        :param layout: the layout ``obstacles`` are the nominal draw of (:meth:`ShuffledBoxes.nominal`)
        """
        course = cls(
            [obstacle.x for obstacle in obstacles],
            [obstacle.end for obstacle in obstacles],
            [obstacle.length for obstacle in obstacles],
            [obstacle.max_height for obstacle in obstacles],
            ["box" if isinstance(obstacle, BoxObstacle) else "slope" for obstacle in obstacles],
            finish_x,
            obstacles,
        )
        if layout is not None:
            course.kinds = [layout.boxes[j].name for j in layout.nominal().order]
            course.cleared_keys = [f"{kind}_cleared" for kind in course.kinds]
            course.kind_cleared = {f"{kind.name}_cleared": 0 for kind in layout.kinds}
        return course

    @classmethod
    def of_draw(cls, layout: ShuffledBoxes, draw: LayoutDraw) -> EpisodeCourse:
        """An episode's draw of ``layout``."""
        boxes = layout.boxes
        order = draw.order.tolist()
        kinds = [boxes[j].name for j in order]
        course = cls(
            draw.starts.tolist(),
            draw.ends.tolist(),
            [boxes[j].length for j in order],
            draw.heights.tolist(),
            kinds,
            draw.finish_x,
            None,
            layout,
            draw,
        )
        course.cleared_keys = [f"{kind}_cleared" for kind in kinds]
        course.kind_cleared = {f"{kind.name}_cleared": 0 for kind in layout.kinds}
        return course

    @property
    def obstacles(self) -> tuple[Obstacle, ...]:
        """The obstacle specs, sorted by x (a draw's are built on demand, not at every reset)."""
        if self._obstacles is None:
            assert self._layout is not None and self._draw is not None
            self._obstacles = layout_obstacles(self._layout, self._draw)
        return self._obstacles

    def info(self) -> dict[str, Any]:
        """The course as in reset ``info``: ``obstacle_x``, ``obstacle_lengths``, ``obstacle_heights``,
        ``obstacle_kinds`` (tuples in course order) and ``finish_x``."""
        return {
            "obstacle_x": tuple(self.starts),
            "obstacle_lengths": tuple(self.lengths),
            "obstacle_heights": tuple(self.heights),
            "obstacle_kinds": tuple(self.kinds),
            "finish_x": self.finish_x,
        }


class CourseBVH:
    """The bounding-volume tree of the course body's geoms, refit after they slide.

    MuJoCo bounds a body's geoms in a tree of boxes in the body's frame (``model.bvh_aabb``, used by the
    broad- and midphase), computed at compile time: a geom slid out of its box stops colliding (measured: a
    cheetah launched at a slid 1 m box ran through it). :meth:`refit` recomputes the tree, children before parents.

    :param model: the compiled course model (see :func:`~sb3_skilltree.envs.model.course_mjcf`)
    :param body: the name of the body holding the course's geoms
    """

    def __init__(self, model: mujoco.MjModel, body: str = "course") -> None:
        self._model = model
        body_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, body)
        first, count = int(model.body_bvhadr[body_id]), int(model.body_bvhnum[body_id])
        self._nodes = slice(first, first + count)
        geoms = model.bvh_nodeid[self._nodes]
        self._leaves = np.flatnonzero(geoms >= 0)  # node index in the body's tree -> geom
        self._leaf_geoms = geoms[self._leaves]
        self._leaf_half = model.geom_aabb[self._leaf_geoms, 3:]
        # internal nodes, children before parents (the tree is stored parents first), with their children
        self._internal = [
            (node, [int(child) for child in model.bvh_child[first + node] if child >= 0])
            for node in reversed(range(count))
            if geoms[node] < 0
        ]
        self._low = np.empty((count, 3))
        self._high = np.empty((count, 3))

    def refit(self) -> None:
        """Recompute the body's bounding boxes (centre, half-size) from its geoms' current places."""
        model = self._model
        low, high = self._low, self._high
        centres = model.geom_pos[self._leaf_geoms] + model.geom_aabb[self._leaf_geoms, :3]
        low[self._leaves] = centres - self._leaf_half
        high[self._leaves] = centres + self._leaf_half
        for node, children in self._internal:
            low[node] = low[children[0]]
            high[node] = high[children[0]]
            for child in children[1:]:
                np.minimum(low[node], low[child], out=low[node])
                np.maximum(high[node], high[child], out=high[node])
        aabb = model.bvh_aabb[self._nodes]  # a view
        aabb[:, :3] = (low + high) / 2
        aabb[:, 3:] = (high - low) / 2


class DrawnHeights:
    """The boxes of a fixed course whose height is drawn per episode (``height=None``), slid up or down at reset.

    :param obstacles: the course, sorted by x (box ``i`` of the course is the geom ``obstacle_i``)
    :param model: the compiled model
    :param profile: the course's terrain profile
    """

    def __init__(self, obstacles: Sequence[Obstacle], model: mujoco.MjModel, profile: TerrainProfile) -> None:
        self._model = model
        self._profile = profile
        boxes = [i for i, obstacle in enumerate(obstacles) if isinstance(obstacle, BoxObstacle)]
        #: (course index, index among boxes, geom id, spec) of each box whose height is drawn
        self._boxes = [
            (i, box_index, mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"obstacle_{i}"), obstacles[i])
            for box_index, i in enumerate(boxes)
            if obstacles[i].height is None
        ]

    def draw(self, rng: np.random.Generator, heights: list[float]) -> None:
        """Draw each box's height (in course order) and slide its geom, sized for its tallest value, up or down.

        :param rng: the env's seeded ``np_random``
        :param heights: the episode's obstacle tops (m), in course order: the drawn boxes' are set
        """
        for i, box_index, geom, obstacle in self._boxes:
            assert isinstance(obstacle, BoxObstacle)
            low, high = obstacle.height_range
            height = float(rng.uniform(low, high))
            self._model.geom_pos[geom, 2] = height - obstacle.max_height / 2
            self._profile.set_box_heights(box_index, height)
            heights[i] = height


class SlidingLayout:
    """A :class:`ShuffledBoxes` layout in a compiled model: puts its box geoms and terrain boxes where a draw says.

    :param layout: the layout
    :param model: the compiled model, with the layout's geoms (:func:`~sb3_skilltree.envs.model.layout_geoms`)
    :param profile: the course's terrain profile, with one box per layout box
    """

    def __init__(self, layout: ShuffledBoxes, model: mujoco.MjModel, profile: TerrainProfile) -> None:
        self._layout = layout
        self._model = model
        self._profile = profile
        self._box_geoms = [
            mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"obstacle_{j}") for j in range(len(layout.boxes))
        ]
        if not np.all(model.geom_quat[self._box_geoms] == (1.0, 0.0, 0.0, 0.0)):
            raise RuntimeError("layout box geoms must be axis-aligned")  # pragma: no cover - layout_geoms makes them so
        self._bvh = CourseBVH(model)

    def place(self, draw: LayoutDraw) -> EpisodeCourse:
        """Slide the box geoms to ``draw``, move the profile's boxes, refit the bounding volumes; the episode's course."""
        course = EpisodeCourse.of_draw(self._layout, draw)
        boxes = self._layout.boxes
        geom_pos = self._model.geom_pos
        starts, ends, heights = course.starts, course.ends, course.heights
        for i, j in enumerate(draw.order.tolist()):
            kind = boxes[j]
            # Each geom is sized for its kind's tallest box: slide its centre (the top then lands at heights[i]).
            geom_pos[self._box_geoms[j], 0] = starts[i] + kind.length / 2
            geom_pos[self._box_geoms[j], 2] = heights[i] - kind.height_range[1] / 2
            self._profile.set_box(i, starts[i], ends[i], heights[i])
        self._bvh.refit()
        return course

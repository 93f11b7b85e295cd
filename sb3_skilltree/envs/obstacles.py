"""Obstacle specs for the HalfCheetah courses: validation, MJCF geoms and the analytic terrain profile.

A course is data: an ordered list of :class:`BoxObstacle` and :class:`SlopeObstacle` laid along the
x axis, measured from the torso's starting position (``x = 0``), or a :class:`ShuffledBoxes` layout whose
boxes are put in a new random order, spacing and heights at every reset. The flat run-up before an obstacle
is simply its ``x``. Everything the engine needs is derived from the specs:

* the MJCF ``<geom>`` elements inserted into the cheetah's world body (:func:`obstacle_geoms`);
* the terrain height profile, a piecewise-linear function of x evaluated with ``np.interp``
  (:class:`TerrainProfile`), which the terrain scan reads and the rewards use;
* for a :class:`ShuffledBoxes` layout, its box geoms (:func:`layout_geoms`), slid into place at every reset,
  and the episode's draw (:meth:`ShuffledBoxes.draw`).
"""

from __future__ import annotations

import functools
import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from xml.etree import ElementTree

import numpy as np

from sb3_skilltree.common.checks import check_int, check_number, check_range

try:  # np.interp's compiled core, without the Python wrapper's argument handling (~1 us per call)
    from numpy._core.multiarray import interp as _compiled_interp
except ImportError:  # pragma: no cover - other numpy layouts
    _compiled_interp = np.interp

#: The cheetah's nose reaches ~0.75 m ahead of the torso centre at reset (reset noise moves it <= 0.1 m):
#: no obstacle may start closer than this to the start.
START_CLEARANCE = 1.0
#: Highest obstacle top allowed, in metres. The resting torso sits at ~0.57 m and the hips at ~0.5 m:
#: anything above 1 m is a wall, not a jumping task.
MAX_HEIGHT = 1.0
#: Half-width (y) of the obstacle geoms; the cheetah moves in the x-z plane, so this only affects renders.
HALF_WIDTH = 0.5

BOX_RGBA = "0.30 0.45 0.80 1"
SLOPE_RGBA = "0.35 0.65 0.40 1"


@dataclass(frozen=True)
class BoxObstacle:
    """A rectangular box in the cheetah's path.

    :param x: distance (m) from the start (torso centre at reset) to the box's near face, >= ``START_CLEARANCE``
    :param height: height of the box's top (m) in (0, ``MAX_HEIGHT``]; ``None`` draws it per episode from
        ``height_range`` with the env's seeded ``np_random``
    :param length: length of the box along x (m), > 0
    :param height_range: ``(low, high)`` range used when ``height`` is ``None``, 0 < low <= high <= ``MAX_HEIGHT``
    """

    x: float
    height: float | None = 0.25
    length: float = 1.0
    height_range: tuple[float, float] = (0.1, 0.35)

    def __post_init__(self) -> None:
        check_number("box x", self.x, START_CLEARANCE, math.inf, low_open=False, high_open=True)
        check_number("box length", self.length, 0.0, 100.0, low_open=True, high_open=False)
        if self.height is not None:
            check_number("box height", self.height, 0.0, MAX_HEIGHT, low_open=True, high_open=False)
        if len(self.height_range) != 2:
            raise ValueError(f"box height_range must be a (low, high) pair, got {self.height_range!r}")
        low, high = self.height_range
        check_number("box height_range low", low, 0.0, MAX_HEIGHT, low_open=True, high_open=False)
        check_number("box height_range high", high, low, MAX_HEIGHT, low_open=False, high_open=False)

    @property
    def end(self) -> float:
        """x of the far edge: clearing the obstacle means the whole torso passed it."""
        return self.x + self.length

    @property
    def max_height(self) -> float:
        """Tallest this box can be (the geom is sized for it and slid down for shorter episodes)."""
        return self.height if self.height is not None else self.height_range[1]


@dataclass(frozen=True)
class SlopeObstacle:
    """A ramp rising at ``angle`` degrees, then a flat plateau at the ramp's top height, then a drop.

    :param x: distance (m) from the start to the foot of the ramp, >= ``START_CLEARANCE``
        (``x = START_CLEARANCE`` is the paper's "no run-up" case)
    :param angle: ramp angle in degrees, in the open interval (0, 45)
    :param length: horizontal length of the ramp (m), > 0; the plateau height is ``length * tan(angle)``,
        which must not exceed ``MAX_HEIGHT``
    :param top_length: length of the plateau after the ramp (m), > 0
    """

    x: float
    angle: float = 10.0
    length: float = 4.0
    top_length: float = 100.0

    def __post_init__(self) -> None:
        check_number("slope x", self.x, START_CLEARANCE, math.inf, low_open=False, high_open=True)
        check_number("slope angle (degrees)", self.angle, 0.0, 45.0, low_open=True, high_open=True)
        check_number("slope length", self.length, 0.0, 100.0, low_open=True, high_open=False)
        check_number("slope top_length", self.top_length, 0.0, 1000.0, low_open=True, high_open=False)
        if self.height > MAX_HEIGHT:
            raise ValueError(
                f"slope height length * tan(angle) = {self.height:.3f} m exceeds {MAX_HEIGHT} m: "
                f"shorten the ramp (length={self.length}) or lower the angle ({self.angle} degrees)"
            )

    @property
    def height(self) -> float:
        """Height of the plateau (m)."""
        return self.length * math.tan(math.radians(self.angle))

    @property
    def max_height(self) -> float:
        return self.height

    @property
    def end(self) -> float:
        """x of the top of the ramp: the slope is cleared once the whole torso is on the plateau."""
        return self.x + self.length

    @property
    def extent_end(self) -> float:
        """x where the plateau ends."""
        return self.x + self.length + self.top_length


Obstacle = BoxObstacle | SlopeObstacle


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


def _extent_end(obstacle: Obstacle) -> float:
    return obstacle.extent_end if isinstance(obstacle, SlopeObstacle) else obstacle.end


def validate_course(obstacles: Sequence[Obstacle]) -> tuple[Obstacle, ...]:
    """Check a course and return its obstacles sorted by x.

    :param obstacles: the obstacle specs
    :raises TypeError: an element is not an obstacle spec
    :raises ValueError: two obstacles overlap
    """
    for i, obstacle in enumerate(obstacles):
        if not isinstance(obstacle, BoxObstacle | SlopeObstacle):
            raise TypeError(f"obstacles[{i}] must be a BoxObstacle or SlopeObstacle, got {type(obstacle).__name__}")
    ordered = tuple(sorted(obstacles, key=lambda o: o.x))
    for before, after in itertools.pairwise(ordered):
        if after.x < _extent_end(before):
            raise ValueError(
                f"obstacles overlap: {type(before).__name__} spanning [{before.x}, {_extent_end(before)}] m and "
                f"{type(after).__name__} starting at x={after.x} m; obstacles must not overlap"
            )
    return ordered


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


class TerrainProfile:
    """Terrain height as a piecewise-linear function of x, evaluated with ``np.interp``.

    Box faces are vertical (two breakpoints at the same x). Heights of boxes drawn per episode are set
    with :meth:`set_box_heights`.

    :param obstacles: the course, sorted by x (see :func:`validate_course`)
    """

    def __init__(self, obstacles: Sequence[Obstacle]) -> None:
        xs: list[float] = [-1e6]
        heights: list[float] = [0.0]
        self._box_slots: list[int] = []  # index into heights of each box's first top breakpoint
        for obstacle in obstacles:
            if isinstance(obstacle, BoxObstacle):
                self._box_slots.append(len(heights) + 1)
                top = obstacle.max_height
                xs += [obstacle.x, obstacle.x, obstacle.end, obstacle.end]
                heights += [0.0, top, top, 0.0]
            else:
                top = obstacle.height
                xs += [obstacle.x, obstacle.end, obstacle.extent_end, obstacle.extent_end]
                heights += [0.0, top, top, 0.0]
        xs.append(1e6)
        heights.append(0.0)
        self.xs = np.asarray(xs, dtype=np.float64)
        self.heights = np.asarray(heights, dtype=np.float64)

    def set_box(self, box_index: int, x: float, end: float, height: float) -> None:
        """Move the ``box_index``-th box (in course order among boxes) to span ``[x, end]`` with top ``height``.

        The caller keeps the boxes in x order (moving every box of a course of boxes at once, as a reset does).
        """
        slot = self._box_slots[box_index]
        self.xs[slot - 1] = self.xs[slot] = x
        self.xs[slot + 1] = self.xs[slot + 2] = end
        self.heights[slot] = self.heights[slot + 1] = height

    def set_box_heights(self, box_index: int, height: float) -> None:
        """Set the top of the ``box_index``-th box (in course order among boxes) to ``height``."""
        slot = self._box_slots[box_index]
        self.heights[slot] = self.heights[slot + 1] = height

    def __call__(self, x: np.ndarray | float) -> np.ndarray:
        """Terrain height (m) at ``x``."""
        return np.asarray(np.interp(x, self.xs, self.heights))

    def heights_at(self, x: np.ndarray) -> np.ndarray:
        """Terrain heights at a float64 array of points (the env's hot path: no argument conversion)."""
        return _compiled_interp(x, self.xs, self.heights)

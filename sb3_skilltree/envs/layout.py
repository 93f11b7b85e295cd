"""Courses laid out anew at every reset: the :class:`ShuffledBoxes` spec and its draws.

A :class:`ShuffledBoxes` layout is data, like the fixed obstacles of :mod:`sb3_skilltree.envs.obstacles`: kinds of
boxes (:class:`BoxKind`) put in a new random order, spacing and heights at every reset, drawn with the env's seeded
``np_random`` only (:meth:`ShuffledBoxes.draw`, one :class:`LayoutDraw` per episode).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from sb3_skilltree.common.checks import check_int, check_number, check_range
from sb3_skilltree.envs.obstacles import MAX_HEIGHT, START_CLEARANCE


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

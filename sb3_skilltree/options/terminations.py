"""Termination conditions as data: named, registered conditions with parameters, stored by name in skill files and
tree specs, so ``load_skill`` restores them without storing code.

A condition is called after each low-level step of its skill's option with the step's observation and ``info`` and an
:class:`OptionContext` (the steps the option has run and the ``info`` of its first step). Whoever runs the skill calls
it: the ``OptionsWrapper`` for its options, a meta-skill for its children (in :meth:`Skill.observe`, which every
runner calls after each step), so a condition that needs more than the observation reads it from ``info``.

Built in (the courses' step ``info`` has the keys they read):

- ``after_steps(steps)``: the option has run ``steps`` low-level steps;
- ``obstacle_within(distance, min_height=0.0)``: the next uncleared obstacle at least ``min_height`` m tall is at
  most ``distance`` m ahead of the front of the head (``info["obstacles_ahead"]``, ``info["x_position"]``; so a low
  box on the way does not hide a tall one behind it);
- ``past_obstacle(distance=0.0, min_height=0.0)``: the torso's rear is at least ``distance`` m past the far end of an
  obstacle at least ``min_height`` m tall that it had not passed by that much when the option started
  (``info["last_cleared_past"]``, ``info["last_cleared_height"]``, ``info["obstacles_cleared"]``).

Add one with :func:`register_termination`; build one from data with :func:`make_termination`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

from sb3_skilltree.common.checks import check_int, check_number
from sb3_skilltree.envs.course import NOSE_OFFSET


@dataclass(frozen=True)
class OptionContext:
    """What a condition knows of the option it may end, besides the step.

    :param steps: low-level steps the option has run, this one included (>= 1)
    :param first_info: the ``info`` of the option's first low-level step
    """

    steps: int
    first_info: Mapping[str, Any]


class Termination:
    """A named termination condition; subclasses are frozen dataclasses whose fields are its parameters."""

    #: The name it is stored and looked up by.
    name: ClassVar[str]

    def __call__(self, observation: Any, info: Mapping[str, Any], context: OptionContext) -> bool:
        """
        :param observation: the observation after the step
        :param info: the step's ``info``
        :param context: the option so far
        :return: whether the option ends here
        """
        raise NotImplementedError

    def to_dict(self) -> dict[str, Any]:
        """:return: ``{"name": ..., **parameters}``, what :func:`make_termination` takes back"""
        return {"name": self.name, **dataclasses.asdict(self)}  # type: ignore[call-overload]

    def _get(self, info: Mapping[str, Any], key: str) -> Any:
        try:
            return info[key]
        except KeyError:
            raise ValueError(
                f"termination {self.name!r} reads info[{key!r}], which this env's step info lacks (a SkillTree course "
                f"gives it); info has {sorted(info)}"
            ) from None

    def _read(self, info: Mapping[str, Any], key: str) -> float:
        return float(self._get(info, key))


#: Registered conditions by name.
TERMINATIONS: dict[str, type[Termination]] = {}


def register_termination(cls: type[Termination]) -> type[Termination]:
    """Register a condition class under its ``name`` (usable as a decorator).

    :param cls: a frozen dataclass subclassing :class:`Termination`
    :return: the class
    :raises ValueError: the name is taken by another class
    """
    if not (isinstance(cls, type) and issubclass(cls, Termination) and dataclasses.is_dataclass(cls)):
        raise TypeError(f"register_termination needs a dataclass subclassing Termination, got {cls!r}")
    if TERMINATIONS.get(cls.name, cls) is not cls:
        raise ValueError(f"termination name {cls.name!r} is already registered by {TERMINATIONS[cls.name].__qualname__}")
    TERMINATIONS[cls.name] = cls
    return cls


def make_termination(spec: str | Mapping[str, Any] | Termination) -> Termination:
    """A condition from data: a registered name (parameters at their defaults) or ``{"name": ..., **parameters}``.

    :param spec: the name, the mapping, or a condition (returned as it is)
    :return: the condition
    :raises ValueError: an unknown name or parameter, or a parameter out of range (naming it)
    :raises TypeError: a spec of another type, or a parameter of the wrong type
    """
    if isinstance(spec, Termination):
        return spec
    if isinstance(spec, str):
        spec = {"name": spec}
    if not isinstance(spec, Mapping):
        raise TypeError(f"a termination is a name or a mapping with 'name' and its parameters, got {spec!r}")
    params = dict(spec)
    name = params.pop("name", None)
    if name not in TERMINATIONS:
        raise ValueError(f"unknown termination {name!r}; registered: {sorted(TERMINATIONS)}")
    cls = TERMINATIONS[name]
    fields = {field.name for field in dataclasses.fields(cls)}  # type: ignore[arg-type]
    unknown = sorted(set(params) - fields)
    if unknown:
        raise ValueError(f"termination {name!r} has no parameter {unknown[0]!r}; its parameters: {sorted(fields)}")
    required = [
        field.name
        for field in dataclasses.fields(cls)  # type: ignore[arg-type]
        if field.default is dataclasses.MISSING and field.default_factory is dataclasses.MISSING
    ]
    missing = [key for key in required if key not in params]
    if missing:
        raise ValueError(f"termination {name!r} needs parameter {missing[0]!r}; its parameters: {sorted(fields)}")
    return cls(**params)


@register_termination
@dataclass(frozen=True)
class AfterSteps(Termination):
    """The option has run ``steps`` low-level steps.

    :param steps: an integer >= 1
    """

    name: ClassVar[str] = "after_steps"
    steps: int

    def __post_init__(self) -> None:
        object.__setattr__(self, "steps", check_int("after_steps steps", self.steps))

    def __call__(self, observation: Any, info: Mapping[str, Any], context: OptionContext) -> bool:
        return context.steps >= self.steps


@register_termination
@dataclass(frozen=True)
class ObstacleWithin(Termination):
    """The next uncleared obstacle at least ``min_height`` m tall is at most ``distance`` m ahead of the front of the head
    (``NOSE_OFFSET`` ahead of the torso's centre; over the obstacle the distance is negative, so it holds there too).

    :param distance: metres, >= 0
    :param min_height: metres, >= 0 (0: any obstacle)
    """

    name: ClassVar[str] = "obstacle_within"
    distance: float
    min_height: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "distance", check_number("obstacle_within distance", self.distance, 0.0))
        object.__setattr__(self, "min_height", check_number("obstacle_within min_height", self.min_height, 0.0))

    def __call__(self, observation: Any, info: Mapping[str, Any], context: OptionContext) -> bool:
        ahead = self._get(info, "obstacles_ahead")
        nose = self._read(info, "x_position") + NOSE_OFFSET
        for near_face, height in ahead:
            if height >= self.min_height:
                return near_face - nose <= self.distance
        return False


@register_termination
@dataclass(frozen=True)
class PastObstacle(Termination):
    """The torso's rear is ``distance`` m past the far end of an obstacle at least ``min_height`` m tall, one it was not
    that far past at the option's first step (so an option started just past a tall box ends there, one started before
    it ends after it).

    :param distance: metres, >= 0
    :param min_height: metres, >= 0 (0: any obstacle)
    """

    name: ClassVar[str] = "past_obstacle"
    distance: float = 0.0
    min_height: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "distance", check_number("past_obstacle distance", self.distance, 0.0))
        object.__setattr__(self, "min_height", check_number("past_obstacle min_height", self.min_height, 0.0))

    def __call__(self, observation: Any, info: Mapping[str, Any], context: OptionContext) -> bool:
        if self._read(info, "last_cleared_height") < self.min_height or self._read(info, "last_cleared_past") < self.distance:
            return False
        first = context.first_info
        return self._read(info, "obstacles_cleared") > self._read(first, "obstacles_cleared") or (
            self._read(first, "last_cleared_past") < self.distance
        )


__all__ = [
    "TERMINATIONS",
    "AfterSteps",
    "ObstacleWithin",
    "OptionContext",
    "PastObstacle",
    "Termination",
    "make_termination",
    "register_termination",
]

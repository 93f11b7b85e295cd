"""Fine-tuning a leaf from a skill file: the file's actor goes into a fresh model, whose critic learns it first.

A skill file keeps only the network that acts (``stored_modules``, for DDPG/TD3/SAC the ``actor``), not the critic
or the optimisers. A leaf that fine-tunes from one (``init_from`` naming a ``pretrained`` node) starts with that
actor (and its target copy) and a fresh critic; :class:`CriticWarmup` keeps the actor frozen for the leaf's
``critic_warmup`` first env steps, so the critic learns to evaluate the actor before its gradient moves it (an
untrained critic's gradient would undo what the actor knows in a few hundred updates).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import torch as th
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback

from sb3_skilltree.common.checks import check_int
from sb3_skilltree.options import load_skill, read_skill_metadata
from sb3_skilltree.tree.nodes import NodeSpec, TreeSpecError

#: Leaf algorithms with a separate actor that a skill file stores and a critic it leaves out.
ACTOR_CRITIC_ALGORITHMS = ("ddpg", "td3", "sac")


def init_actor_from_skill(model: BaseAlgorithm, path: str | Path, node_name: str) -> None:
    """Copy a skill file's actor into ``model``'s actor (and actor target, where the algorithm has one).

    :param model: a fresh DDPG/TD3/SAC model of the leaf
    :param path: the skill file (a leaf skill of the same algorithm and network sizes)
    :param node_name: the leaf's name, for error messages
    :raises ValueError: another algorithm, a file without an actor, or an actor whose shapes differ from the model's
    """
    stored = read_skill_metadata(path)["skill"]
    algorithm = str(stored["algorithm"]).lower()
    expected = type(model).__name__.lower()
    if algorithm != expected or algorithm not in ACTOR_CRITIC_ALGORITHMS:
        raise ValueError(f"node {node_name!r}: init_from {str(path)!r} holds a {algorithm} skill, the node trains {expected}")
    if "children" in stored or "actor" not in (stored.get("stored_modules") or ["actor"]):
        raise ValueError(f"node {node_name!r}: init_from {str(path)!r} is not a leaf skill with an actor")
    actor: th.nn.Module = load_skill(path).policy.actor  # type: ignore[union-attr, assignment]
    try:
        model.policy.actor.load_state_dict(actor.state_dict())  # type: ignore[union-attr]
    except RuntimeError as error:
        raise ValueError(
            f"node {node_name!r}: the actor of {str(path)!r} does not fit the node's policy (net_arch?): {error}"
        ) from None
    target = getattr(model.policy, "actor_target", None)
    if target is not None:
        target.load_state_dict(actor.state_dict())


def check_critic_warmup(where: str, raw: Mapping[str, Any], steps: int) -> int:
    """A leaf's ``critic_warmup`` (0 without one): fewer steps than its budget, on an actor-critic algorithm."""
    critic_warmup = raw.get("critic_warmup", 0)
    try:
        critic_warmup = check_int("critic_warmup", critic_warmup, 0)
    except (TypeError, ValueError) as error:
        raise TreeSpecError(f"{where}: {error}") from None
    if critic_warmup and raw["algorithm"] not in ACTOR_CRITIC_ALGORITHMS:
        raise TreeSpecError(f"{where}: critic_warmup needs an actor-critic leaf {list(ACTOR_CRITIC_ALGORITHMS)}")
    if critic_warmup >= steps:
        raise TreeSpecError(f"{where}: critic_warmup {critic_warmup} leaves none of the {steps} steps to the actor")
    return critic_warmup


def check_init_from(path: Path, node: NodeSpec, source: NodeSpec | None) -> None:
    """A leaf's ``init_from``: a trained leaf of its algorithm, or a pretrained one's actor with a critic warm-up."""
    where = f"{path}: node {node.name!r}: init_from {node.init_from!r}"
    if source is None or not source.is_leaf or source.algorithm != node.algorithm:
        raise TreeSpecError(f"{where} must be a {node.algorithm} leaf of this spec (trained or pretrained)")
    if source.is_pretrained and node.algorithm not in ACTOR_CRITIC_ALGORITHMS:
        raise TreeSpecError(f"{where} is a pretrained skill: only {list(ACTOR_CRITIC_ALGORITHMS)} leaves start from one")
    if source.is_pretrained and not node.critic_warmup:
        raise TreeSpecError(
            f"{where} is a pretrained skill, whose file keeps the actor and no critic: set critic_warmup (env steps "
            f"with the actor frozen while the fresh critic learns)"
        )


class CriticWarmup(BaseCallback):
    """Freeze the actor until the model has taken ``steps`` env steps: only the critic learns meanwhile.

    The actor's parameters stop requiring gradients, so SB3's actor loss still runs (through the critic) but its
    optimiser step leaves them as they are, and the soft update keeps the actor target equal to them. Resumes
    from a checkpoint by the step count.

    :param steps: env steps (``model.num_timesteps``) with the actor frozen, >= 1
    """

    def __init__(self, steps: int) -> None:
        super().__init__()
        self.steps = check_int("critic_warmup", steps)
        self.frozen = False

    def _set_frozen(self, frozen: bool) -> None:
        actor: th.nn.Module = self.model.policy.actor  # type: ignore[union-attr, assignment]
        for parameter in actor.parameters():
            parameter.requires_grad_(not frozen)
        self.frozen = frozen

    def _on_training_start(self) -> None:
        if not hasattr(self.model.policy, "actor"):
            raise TypeError(f"critic_warmup needs an actor-critic model, got {type(self.model).__name__}")
        self._set_frozen(self.model.num_timesteps < self.steps)

    def _on_step(self) -> bool:
        if self.frozen and self.model.num_timesteps >= self.steps:
            self._set_frozen(False)
        return True

    def _on_training_end(self) -> None:
        if self.frozen:  # a short learn() call: leave the model trainable
            self._set_frozen(False)

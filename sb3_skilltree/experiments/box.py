"""The ``box`` experiment: how each algorithm learns the jumping skill as it is made here, a walker fine-tuned on boxes
of drawn heights, and the NAF variants of docs/naf.md's findings (one arm each)."""

from __future__ import annotations

from dataclasses import replace
from typing import Any

from sb3_skilltree.experiments.arms import Arm, Experiment
from sb3_skilltree.experiments.settings import NAF_WALKER, SHORT_RUN, TRAIN_KWARGS


def _variant(arm: Arm, suffix: str, what: str, overrides: dict[str, Any], **fields: Any) -> Arm:
    """``arm`` with ``overrides`` on top of its own, named ``<name>_<suffix>`` and labelled ``<label>, <what>``."""
    return replace(
        arm, name=f"{arm.name}_{suffix}", label=f"{arm.label}, {what}", overrides={**arm.overrides, **overrides}, **fields
    )


def box_experiment() -> Experiment:
    """The ``box`` experiment's arms: walkers, their fine-tunes on boxes, and the NAF variants."""
    walk, box, drawn = "SkillTree/CheetahWalk-v0", "SkillTree/CheetahBox-v0", {"box_height": None}
    # The jumper recipe's noise (std 0.1) pinned for NAF: the box course's NAF entry is this experiment's best fine-tune,
    # at std 0.5
    recipe_noise = {"noise_std": 0.1}
    tuning: dict[str, dict[str, Any]] = {"DDPG": {}, "NAF": {**NAF_WALKER, **recipe_noise}}
    walkers = tuple(
        Arm(
            f"{algo.lower()}_walk",
            f"{algo} walker",
            algo,
            walk,
            30_000,
            TRAIN_KWARGS,
            overrides=SHORT_RUN,
            group="walker",
            keep_buffer=algo == "DDPG",  # for ddpg_box_buf
        )
        for algo in ("DDPG", "NAF")
    )
    jumpers = tuple(
        Arm(
            f"{algo.lower()}_box",
            f"{algo} walker fine-tuned on boxes",
            algo,
            box,
            30_000,
            {**drawn, **TRAIN_KWARGS},
            eval_kwargs=drawn,
            overrides={"learning_starts": 1000, **tuning[algo]},
            group="jumper",
            init_from=f"{algo.lower()}_walk",
        )
        for algo in ("DDPG", "NAF")
    )
    # NAF's fine-tuning with the zoo's 10k warm-up instead of the jumper recipe's 1k (a fresh buffer of random actions)
    naf = jumpers[1]
    longer = replace(
        naf,
        name="naf_box_ls10k",
        label="NAF walker fine-tuned on boxes, 10k warm-up",
        overrides={**naf.overrides, "learning_starts": 10_000},
        group=None,
    )
    # Batch norm on the hidden layers only: the walker's input normaliser had variance 0 on the flat course's terrain scan
    hidden_bn = {**NAF_WALKER, "policy_kwargs": {**NAF_WALKER["policy_kwargs"], "batch_norm_input": False}}
    hidden_walker = replace(
        walkers[1],
        name="naf_walk_hbn",
        label="NAF walker, batch norm on hidden layers only",
        overrides={**SHORT_RUN, **hidden_bn},
        group=None,
        keep_buffer=True,
    )
    hidden_jumper = replace(
        naf,
        name="naf_box_hbn",
        label="NAF walker (hidden batch norm) fine-tuned on boxes",
        overrides={**naf.overrides, **hidden_bn},
        group=None,
        init_from=hidden_walker.name,
    )
    # Fine-tuning that keeps the walker's replay buffer (its 30k flat-ground transitions stay in every batch's draw)
    kept = tuple(
        replace(jumper, name=f"{jumper.name}_buf", label=f"{jumper.label}, walker's buffer kept", group=None, init_buffer=True)
        for jumper in (jumpers[0], hidden_jumper)
    )
    # Wider exploration: NAF-P's N(mu, c P^-1) (wide where P is near singular), and normal noise of std 0.3 or 0.5 for
    # both algorithms instead of the recipe's 0.1; each fine-tunes its walker with the walker's buffer kept
    explored = (
        replace(
            kept[1],
            name="naf_box_hbn_buf_p",
            label=f"{kept[1].label}, NAF-P exploration",
            overrides={**kept[1].overrides, "noise_type": None, "exploration_noise": "P"},
        ),
        *(
            replace(
                jumper,
                name=f"{jumper.name}_n{round(10 * std)}",
                label=f"{jumper.label}, noise std {std}",
                overrides={**jumper.overrides, "noise_std": std},
            )
            for std in (0.3, 0.5)
            for jumper in kept
        ),
    )
    noisy = {arm.name: arm for arm in explored}
    # Twice the fine-tuning budget, each algorithm at its best noise (NAF std 0.5, DDPG the recipe's 0.1)
    naf_n5 = noisy[f"{kept[1].name}_n5"]
    doubled = tuple(
        replace(jumper, name=f"{jumper.name}_60k", label=f"{jumper.label}, 60k steps", steps=60_000)
        for jumper in (kept[0], naf_n5)
    )
    # NAF's 60k fine-tune with clipped double-V targets (n_critics=2, as TD3 against overestimation), its walker too
    twin_kwargs = {**hidden_bn["policy_kwargs"], "n_critics": 2}
    twin_walker = _variant(hidden_walker, "twin", "twin NAF networks", {"policy_kwargs": twin_kwargs})
    twin = _variant(doubled[1], "twin", "twin NAF networks", {"policy_kwargs": twin_kwargs}, init_from=twin_walker.name)
    # The same at noise std 0.3: with the value held, is std 0.5 still the best, or does it make the jumper flip?
    naf_n3 = noisy[f"{kept[1].name}_n3"]
    twin_n3 = replace(
        twin,
        name=f"{naf_n3.name}_60k_twin",
        label=f"{naf_n3.label}, 60k steps, twin NAF networks",
        overrides={**twin.overrides, "noise_std": naf_n3.overrides["noise_std"]},
    )
    # The std 0.5 twins at a third of the learning rate: does a slower fine-tune keep every seed's jumper upright?
    twin_lr3 = _variant(twin, "lr3", "learning rate 3e-4", {"learning_rate": 3e-4})
    # The std 0.5 twins with the noise falling linearly to the recipe's 0.1 at step 59k: wide to find the jump, narrow to
    # keep it
    decay = {"noise_std_final": 0.1, "noise_decay_steps": 59_000}
    twin_decay = _variant(twin, "decay", "noise std 0.5 falling to 0.1", decay)
    # The std 0.5 twins with 3-step returns: V overestimated at the box's face (standing there earns ~-0.1 a step) is
    # corrected three times as fast as by 1-step targets, which bootstrap from the same overestimated face
    twin_nstep = _variant(twin, "nstep3", "3-step returns", {"n_steps": 3})
    # The paper's layout: one MLP each for V, mu and L (share_trunk=False), walker and std 0.5 twin fine-tune both, so that
    # mu's features are not shaped by the value regression
    separate = {"policy_kwargs": {**twin_kwargs, "share_trunk": False}}
    separate_walker = _variant(twin_walker, "sep", "one MLP per head", separate)
    twin_separate = _variant(twin, "sep", "one MLP per head", separate, init_from=separate_walker.name)
    # With the value held by separate networks, what is left is flips: the noise falling to the recipe's 0.1 by the end
    separate_decay = _variant(twin_separate, "decay", "noise std 0.5 falling to 0.1", decay)
    return Experiment(
        name="box",
        title="Jumping skill as it is made here: DDPG vs NAF, each fine-tuning its own walker on boxes of drawn heights",
        paper_claim="NAF models performed much better than DDPG models (for the basic skills).",
        arms=(
            *walkers,
            *jumpers,
            longer,
            hidden_walker,
            hidden_jumper,
            *kept,
            *explored,
            *doubled,
            twin_walker,
            twin,
            twin_n3,
            twin_lr3,
            twin_decay,
            twin_nstep,
            separate_walker,
            twin_separate,
            separate_decay,
        ),
        metrics=("return", "obstacles_cleared", "success", "flipped"),
        final_episodes=20,
    )

"""The checks of a tree spec across its nodes (:mod:`sb3_skilltree.tree.checks`), as ``load_tree_spec`` makes them."""

import numpy as np
import pytest

from sb3_skilltree.tree.build import node_setup
from sb3_skilltree.tree.spec import TreeSpecError, load_tree_spec
from tests.test_tree_spec import LEAVES, write


def test_hyperparameters_are_checked_before_any_training(tmp_path):
    (tmp_path / "bad.yml").write_text("default:\n  learning_startz: 10\n")
    text = (
        "root: x\nnodes:"
        + LEAVES
        + "  x: {algorithm: ddpg, course: SkillTree/CheetahWalk-v0, steps: 5, hyperparams: bad.yml}\n"
    )
    with pytest.raises(TreeSpecError, match=r"node 'x': .*DDPG does not accept 'learning_startz'"):
        load_tree_spec(write(tmp_path, text))
    # An override of the noise's scale needs a noise for it to scale (hp.yml has no noise_type).
    text = (
        "root: x\nnodes:"
        + LEAVES
        + "  x: {algorithm: ddpg, course: SkillTree/CheetahWalk-v0, steps: 5, hyperparams: hp.yml,\n"
    )
    text += "     overrides: {noise_std: 0.3}}\n"
    with pytest.raises(TreeSpecError, match=r"node 'x': .*noise_std needs a noise_type"):
        load_tree_spec(write(tmp_path, text))
    # A decaying noise is a noise override too, checked before training.
    decaying = "     overrides: {noise_type: normal, noise_std: 0.5, noise_std_final: 0.1, noise_decay_steps: 0}}\n"
    plain = "     overrides: {noise_std: 0.3}}\n"
    with pytest.raises(TreeSpecError, match=r"node 'x': .*decay_steps must be an integer >= 1"):
        load_tree_spec(write(tmp_path, text.replace(plain, decaying)))
    spec = load_tree_spec(write(tmp_path, text.replace(plain, decaying.replace(": 0}", ": 5}"))))
    noise = node_setup(spec.nodes["x"], n_actions=6).kwargs["action_noise"]
    assert noise.decay_steps == 5 and np.allclose(noise.final_sigma, 0.1)

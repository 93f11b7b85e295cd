"""rl-zoo3 with NAF and the SkillTree courses: ``python -m sb3_skilltree.zoo train|enjoy|record_video ...``.

rl-zoo3's ``--gym-packages`` imports a package after argparse has run, so it can register environments but
not add an algorithm (``--algo`` choices are fixed by then). This shim puts :class:`~sb3_skilltree.naf.NAF`
into rl-zoo3's registry (``rl_zoo3.utils.ALGOS``) and its Optuna sampler tables first, adds
``--gym-packages sb3_skilltree`` and, for ``train``, our ``zoo_hyperparams/<algo>.yml`` as the default
``--conf-file``, then runs rl-zoo3 itself, so every rl-zoo3 flag works::

    python -m sb3_skilltree.zoo train --algo naf --env SkillTree/CheetahBox-v0 -n 20000 --seed 0
    python -m sb3_skilltree.zoo train --algo naf --env Pendulum-v1 -optimize --n-trials 20 --storage study.log

``train`` adds two things rl-zoo3 lacks, without forking it: rl-zoo3's ``train()`` builds its
``ExperimentManager`` through the name ``rl_zoo3.train.ExperimentManager``, which we point at
:class:`~sb3_skilltree.zoo.manager.SkillTreeExperimentManager` (a subclass overriding six methods, each
delegating to rl-zoo3's) for the duration of the call.

**Interrupt and resume.** SIGTERM is turned into ``KeyboardInterrupt`` (SIGINT), which rl-zoo3 already
catches in ``learn`` to save the model (and, with ``--save-replay-buffer``, ``replay_buffer.pkl``) before
exiting. ``--save-freq`` checkpoints also carry the replay buffer (and VecNormalize statistics) when
``--save-replay-buffer`` is given; rl-zoo3's own ``CheckpointCallback`` saves the model only. ``--resume``
(ours) finds the latest checkpoint of the same ``--algo``/``--env`` under ``-f`` (the newest run folder
``<env>_<id>`` that holds one; in it the interrupt/final save or the ``rl_model_<steps>_steps.zip`` with the
most steps, preferring one whose replay buffer was written completely), passes it to rl-zoo3 as
``-i`` and loads *its* replay buffer (rl-zoo3 only looks for ``replay_buffer.pkl`` beside the model).
rl-zoo3's ``learn`` calls ``model.learn(n)``, which resets ``num_timesteps`` and trains ``n`` more steps;
when resuming we call ``model.learn(n - done, reset_num_timesteps=False)`` instead, so ``-n`` stays the
total and the step count carries on. A resumed run writes to a new run folder, as rl-zoo3 always does::

    python -m sb3_skilltree.zoo train --algo ddpg --env Pendulum-v1 --save-freq 5000 --save-replay-buffer
    python -m sb3_skilltree.zoo train --algo ddpg --env Pendulum-v1 --save-freq 5000 --save-replay-buffer --resume

**Sweeps on many workers.** With ``-optimize``, the Optuna storage gets heartbeats, so the trial of a worker
that died is failed after ``--grace-period`` seconds and re-run with the same parameters by another worker,
and rl-zoo3's ``--max-total-trials`` is a global budget of COMPLETE + PRUNED trials over all workers; see
:mod:`sb3_skilltree.zoo.manager`. Without ``--storage`` the study goes to a journal file (rather than
rl-zoo3's in-memory default, so that a sweep survives its process), ``<log-folder>/<algo>/<env>_optuna.log``;
without ``--study-name`` Optuna names a new study on each run (the name is printed: pass it with that file
as ``--storage`` to continue the study or add workers)::

    python -m sb3_skilltree.zoo train --algo naf --env Pendulum-v1 -optimize --max-total-trials 100 \\
        --storage postgresql://user@host/db --study-name naf-pendulum   # the same command on every machine

Our flags, removed before rl-zoo3 parses the rest: ``--resume``, ``--heartbeat-interval`` (seconds,
default 60), ``--grace-period`` (seconds, default twice the interval) and ``--max-retry`` (times a trial
of a dead worker is re-run, default 3, -1: no limit).

Note: rl-zoo3 ``eval``s the ``policy_kwargs`` strings of the YAML it reads; this project's own loaders never do.

The package: :mod:`~sb3_skilltree.zoo.options` (our flags and the checkpoint ``--resume`` finds; no rl-zoo3
needed), :mod:`~sb3_skilltree.zoo.manager` (the ``ExperimentManager`` subclass and the Optuna storage; imports
rl-zoo3 and Optuna) and :mod:`~sb3_skilltree.zoo.cli` (``main``, which imports the manager only to train).
"""

from sb3_skilltree.zoo.cli import COMMANDS, INSTALL_HINT, main, register_naf, zoo_argv
from sb3_skilltree.zoo.options import Checkpoint, ZooOptions, find_checkpoint, split_options

__all__ = [
    "COMMANDS",
    "INSTALL_HINT",
    "Checkpoint",
    "ZooOptions",
    "find_checkpoint",
    "main",
    "register_naf",
    "split_options",
    "zoo_argv",
]

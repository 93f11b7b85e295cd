"""Arms that start from another arm's runs (``Arm.init_from``): order, weights, budget, report and bad input."""

import json
from dataclasses import replace

import numpy as np
import pytest
import torch as th
from stable_baselines3 import DDPG
from stable_baselines3.common.save_util import load_from_pkl

from sb3_skilltree.common.paths import zoo_hyperparams_dir
from sb3_skilltree.experiments import Arm, launch, check_experiment, get_experiment, run_experiment, write_report
from sb3_skilltree.experiments.export import export_run_skill
from sb3_skilltree.experiments.launch import _waves
from sb3_skilltree.experiments.runner import run_dir, run_one
from sb3_skilltree.experiments.training import RunContext, arm_setup
from sb3_skilltree.hyperparams import algorithm_kwargs
from sb3_skilltree.naf import NAF
from sb3_skilltree.options import read_skill_metadata
from sb3_skilltree.options.training_chain import read_training_chain
from tests.test_experiments_runner import TINY, tiny_experiment

WALK, BOX = "SkillTree/CheetahWalk-v0", "SkillTree/CheetahBox-v0"


def chain_experiment(**changes):
    """A walker, a jumper fine-tuned from it and one fine-tuned from the jumper, listed last first."""
    walker = Arm("walk", "walker", "DDPG", WALK, 300, overrides=TINY)
    jumper = Arm("box", "jumper", "DDPG", BOX, 200, {"box_height": None}, overrides=TINY, init_from="walk")
    again = Arm("box2", "jumper, again", "DDPG", BOX, 200, overrides=TINY, init_from="box")
    return tiny_experiment(**{"arms": (again, jumper, walker), "seeds": (0, 1), "eval_interval": 100, **changes})


def test_runs_go_after_the_runs_they_start_from_with_their_weights(tmp_path, monkeypatch):
    experiment = chain_experiment()
    started: dict[tuple[str, int], dict[str, th.Tensor]] = {}
    make_model = RunContext.make_model

    def recording(context):
        model = make_model(context)
        started[context.arm.name, context.seed] = parameters(model)
        return model

    monkeypatch.setattr(RunContext, "make_model", recording)
    results = run_experiment(experiment, runs_dir=tmp_path, workers=1, progress_bar=False, log=lambda _: None)
    assert [(r["arm"]["name"], r["seed"]) for r in results] == [(a, s) for a in ("box2", "box", "walk") for s in (0, 1)]
    for name, base in (("box", "walk"), ("box2", "box")):
        for seed in (0, 1):
            finished = parameters(DDPG.load(run_dir(tmp_path, experiment, experiment.arm(base), seed) / "model.zip"))
            assert started[name, seed].keys() == finished.keys()
            assert all(th.equal(started[name, seed][k], finished[k]) for k in finished), (name, seed)
    other = parameters(DDPG.load(run_dir(tmp_path, experiment, experiment.arm("walk"), 1) / "model.zip"))
    assert not th.equal(started["box", 0]["policy/actor.mu.0.weight"], other["policy/actor.mu.0.weight"])
    # Each arm's whole budget counts the runs it starts from (all of its chain), and the report says so
    by_name = {(r["arm"]["name"], r["seed"]): r for r in results}
    assert by_name["box", 0]["skill_training_steps"] == 300 and by_name["box2", 1]["skill_training_steps"] == 500
    assert by_name["walk", 0]["skill_training_steps"] == 0 and by_name["box", 0]["low_level_steps"] == 200
    text = write_report(experiment, tmp_path)
    assert "| jumper | 0,1 | 200 | 200 (+300 earlier runs = 500) |" in text
    assert "| jumper, again | 0,1 | 200 | 200 (+500 earlier runs = 700) |" in text
    assert (tmp_path / "tiny" / "report_budget.png").stat().st_size > 1000
    # An exported run's command trains the runs it starts from first
    path = export_run_skill(experiment, "box2", 1, tmp_path, tmp_path / "jumper.skill.pt")
    metadata = read_skill_metadata(path)["skill"]["metadata"]
    assert metadata["training_command"].endswith("tiny --arms walk box box2 --seeds 1")
    assert metadata["training_chain"] == {"tiny/walk/seed1": 300, "tiny/box/seed1": 200, "jumper": 200}
    assert read_training_chain(path) == metadata["training_chain"]


def parameters(model) -> dict[str, th.Tensor]:
    """A DDPG model's networks and its optimisers' moments, by name."""
    tensors = {f"policy/{k}": v.clone() for k, v in model.policy.state_dict().items()}
    for net in ("actor", "critic"):
        for index, state in getattr(model, net).optimizer.state_dict()["state"].items():
            tensors.update({f"{net}.optimizer/{index}/{k}": th.as_tensor(v).clone() for k, v in state.items()})
    return tensors


def test_waves_follow_the_init_from_chain_and_keep_the_order():
    experiment = chain_experiment()
    todo = [(arm, seed) for arm in experiment.arms for seed in (0, 1)]
    waves = _waves(experiment, todo)
    assert [[(a.name, s) for a, s in wave] for wave in waves] == [
        [("walk", 0), ("walk", 1)],
        [("box", 0), ("box", 1)],
        [("box2", 0), ("box2", 1)],
    ]
    assert _waves(experiment, todo[:2]) == [todo[:2]]  # only later arms left to run: their bases have finished


def test_parallel_workers_run_the_waves_in_turn(tmp_path):
    experiment = chain_experiment(arms=chain_experiment().arms[1:])
    results = run_experiment(experiment, runs_dir=tmp_path, workers=2, progress_bar=False, log=lambda _: None)
    assert sorted((r["arm"]["name"], r["seed"]) for r in results) == [("box", 0), ("box", 1), ("walk", 0), ("walk", 1)]
    finished = max((run_dir(tmp_path, experiment, experiment.arm("walk"), s) / "result.json").stat().st_mtime for s in (0, 1))
    for seed in (0, 1):  # the jumpers' wave started once both walkers had finished
        log = (run_dir(tmp_path, experiment, experiment.arm("box"), seed) / "lease.log").read_text()
        assert json.loads(log.splitlines()[0])["heartbeat"] >= finished


def test_ray_runs_the_waves_in_turn(tmp_path, monkeypatch):
    calls = []

    def run_on_ray(experiment, todo, runs_dir, *args):
        calls.append([(arm.name, seed) for arm, seed in todo])
        for arm, seed in todo:  # what a finished run leaves behind
            folder = run_dir(runs_dir, experiment, arm, seed)
            folder.mkdir(parents=True)
            (folder / "result.json").write_text(json.dumps({"arm": arm.name, "seed": seed}))

    monkeypatch.setattr(launch, "import_ray", lambda: None)
    monkeypatch.setattr(launch, "run_on_ray", run_on_ray)
    results = run_experiment(chain_experiment(), runs_dir=tmp_path, backend="ray", log=lambda _: None)
    assert calls == [[("walk", 0), ("walk", 1)], [("box", 0), ("box", 1)], [("box2", 0), ("box2", 1)]]
    assert len(results) == 6


def test_a_finished_base_without_its_model_is_refused_before_training(tmp_path):
    experiment = chain_experiment(arms=chain_experiment().arms[1:], seeds=(0,))
    run_experiment(replace(experiment, arms=experiment.arms[1:]), runs_dir=tmp_path, workers=1, progress_bar=False)
    folder = run_dir(tmp_path, experiment, experiment.arm("walk"), 0)
    (folder / "model.zip").unlink()
    with pytest.raises(
        ValueError,
        match=r"init_from 'walk' seed 0 finished without its model.zip \(not in .*seed0\), so .* delete .*seed0 to train",
    ):
        check_experiment(experiment, None, tmp_path)


def test_a_run_whose_base_has_not_finished_is_refused_before_writing(tmp_path):
    experiment = chain_experiment()
    with pytest.raises(RuntimeError, match=r"tiny/box seed 0 starts from walk seed 0, which has not finished"):
        run_one(experiment, experiment.arm("box"), 0, tmp_path, progress_bar=False)
    assert not run_dir(tmp_path, experiment, experiment.arm("box"), 0).exists()


def test_with_steps_keeps_the_chain():
    experiment = chain_experiment().with_steps(400)
    assert experiment.arm("box").init_from == "walk" and experiment.earlier_steps(experiment.arm("box2")) == 800


def _with(experiment, name, **changes):
    return replace(experiment, arms=tuple(replace(a, **changes) if a.name == name else a for a in experiment.arms))


@pytest.mark.parametrize(
    "build, match",
    [
        (lambda e: _with(e, "box", init_from="run"), r"arm 'box': init_from 'run' is not one of its arms"),
        (lambda e: replace(e, arms=e.arms[:2]), r"init_from 'walk' is not one of its arms .* \(if --arms left it out"),
        (lambda e: _with(e, "walk", init_from="box2"), r"init_from form a cycle: box2 -> box -> walk -> box2"),
        (lambda e: _with(e, "box", init_from="box"), r"init_from form a cycle: box2 -> box -> box$"),
        (lambda e: _with(e, "walk", algorithm="TD3"), r"init_from 'walk' trains TD3, this arm DDPG: must match"),
        (lambda e: _with(e, "walk", course="Pendulum-v1"), r"init_from 'walk': its course's spaces .* differ from"),
        (
            lambda e: _with(e, "walk", overrides={**TINY, "policy_kwargs": {"net_arch": [8]}}),
            r"init_from 'walk': its policy_kwargs \{'net_arch': \[8\]\} differ from this arm's \{'net_arch': \[16, 16\]\}",
        ),
        (lambda e: _with(e, "walk", seeds=(0,)), r"arm 'box': seeds \[1\] have no run of init_from 'walk'"),
        (lambda e: _with(e, "box", budget_of="walk"), r"arm 'box': budget_of 'walk' with init_from 'walk': the runs it"),
        (
            lambda e: _with(e, "walk", shipped="walk", overrides={}, steps=1),
            r"init_from 'walk': both arms must train flat agents",
        ),
        (
            lambda e: _with(e, "box", algorithm="DQN", course="SkillTree/CheetahSteps-v0", skills=("walk",), overrides={}),
            r"arm 'box2': init_from 'box': both arms must train flat agents",
        ),
        (
            lambda e: replace(e, arms=(replace(e.arm("walk"), shipped="walk", init_from="walk", overrides={}),)),
            r"a shipped arm trains nothing, so its init_from would be ignored",
        ),
    ],
)
def test_bad_init_from_is_refused_before_training(tmp_path, build, match):
    with pytest.raises(ValueError, match=match):
        check_experiment(build(chain_experiment()), None, tmp_path)
    assert not (tmp_path / "tiny").exists()


def test_the_box_experiment_fine_tunes_each_algorithms_walker(tmp_path):
    experiment = get_experiment("box")
    check_experiment(experiment, None, tmp_path)
    for algorithm in ("ddpg", "naf"):
        arm = experiment.arm(f"{algorithm}_box")
        assert arm.init_from == f"{algorithm}_walk" and experiment.earlier_steps(arm) == 30_000
        assert arm.env_kwargs["box_height"] is None and arm.eval_kwargs == {"box_height": None}
    # NAF's fine-tuning keeps what its walker trained with: the walk course's NAF entry, reward scale included
    walker, jumper = (experiment.arm(name) for name in ("naf_walk", "naf_box"))
    setups = [arm_setup(a, 6) for a in (walker, jumper)]
    assert setups[0][2]["gradient_steps"] == setups[1][2]["gradient_steps"] == 2
    assert json.dumps(setups[0][2]["policy_kwargs"]) == json.dumps(setups[1][2]["policy_kwargs"])


def test_the_box_courses_naf_entry_is_the_box_experiments_best_fine_tune():
    experiment = get_experiment("box")
    entry, zoo = algorithm_kwargs(NAF, "SkillTree/CheetahBox-v0", zoo_hyperparams_dir() / "naf.yml", n_actions=6)
    arm = experiment.arm("naf_box_hbn_buf_n5_60k_twin_sep")
    _, _, best = arm_setup(arm, 6)
    assert [(wrapper.__name__, kwargs) for wrapper, kwargs in zoo["env_wrapper"]] == [("ScaleReward", {"scale": 0.1})]
    assert arm.overrides["env_wrapper"] == [{"sb3_skilltree.wrappers.ScaleReward": {"scale": 0.1}}]
    # The same learner; only the warm-up is the fine-tune's own (a fine-tune starts from a walker's buffer)
    assert best.pop("learning_starts") == 1000 and entry.pop("learning_starts") == 10_000
    assert json.dumps(best["policy_kwargs"]) == json.dumps(entry["policy_kwargs"])
    assert repr(best.pop("action_noise")) == repr(entry.pop("action_noise"))
    assert best == entry
    # The recipe's arms keep their std 0.1, which the box entry had when they were measured
    for name in ("naf_box", "naf_box_hbn", "naf_box_hbn_buf", "naf_box_ls10k"):
        assert np.allclose(arm_setup(experiment.arm(name), 6)[2]["action_noise"]._sigma, 0.1), name


def test_an_init_buffer_run_starts_with_its_bases_transitions(tmp_path, monkeypatch):
    experiment = chain_experiment(seeds=(0,))
    experiment = _with(_with(experiment, "box", init_buffer=True), "walk", keep_buffer=True)
    started = {}
    make_model = RunContext.make_model

    def recording(context):
        model = make_model(context)
        buffer = model.replay_buffer
        started[context.arm.name] = (buffer.buffer_size, buffer.pos, buffer.observations[: buffer.pos].copy())
        return model

    monkeypatch.setattr(RunContext, "make_model", recording)
    run_experiment(experiment, runs_dir=tmp_path, workers=1, progress_bar=False, log=lambda _: None)
    folders = {name: run_dir(tmp_path, experiment, experiment.arm(name), 0) for name in ("walk", "box", "box2")}
    # Only the keep_buffer arm's run keeps its buffer; the checkpoints are gone
    assert [(folders[n] / "replay_buffer.pkl").is_file() for n in ("walk", "box", "box2")] == [True, False, False]
    assert not any((folder / "checkpoints").exists() for folder in folders.values())
    walked = load_from_pkl(folders["walk"] / "replay_buffer.pkl")
    assert walked.full and walked.buffer_size == 300  # the walker's own 300 steps
    # The jumper's buffer holds the walker's 300 transitions, oldest first, and room for its own 200
    size, pos, observations = started["box"]
    assert (size, pos) == (500, 300)
    assert np.array_equal(observations, walked.observations)
    assert started["box2"][:2] == (200, 0) and started["walk"][:2] == (300, 0)  # a plain init_from starts empty


def test_init_buffer_bad_input_is_refused_before_training(tmp_path):
    experiment = chain_experiment(seeds=(0,))
    with pytest.raises(ValueError, match=r"arm 'walk': init_buffer=True needs init_from"):
        check_experiment(_with(experiment, "walk", init_buffer=True), None, tmp_path)
    with pytest.raises(TypeError, match=r"arm 'box': init_buffer must be a bool, got 'yes'"):
        check_experiment(_with(experiment, "box", init_buffer="yes"), None, tmp_path)
    with pytest.raises(TypeError, match=r"arm 'walk': keep_buffer must be a bool, got 1"):
        check_experiment(_with(experiment, "walk", keep_buffer=1), None, tmp_path)
    with pytest.raises(ValueError, match=r"init_from 'walk', whose runs do not keep their replay buffer: set keep_buffer"):
        check_experiment(_with(experiment, "box", init_buffer=True), None, tmp_path)
    experiment = _with(experiment, "walk", keep_buffer=True)
    small = {**TINY, "buffer_size": 400}
    with pytest.raises(ValueError, match=r"buffer_size 400 is less than this arm's 200 steps plus the 300 transitions"):
        check_experiment(_with(experiment, "box", init_buffer=True, overrides=small), None, tmp_path)
    scaled = {**TINY, "env_wrapper": [{"sb3_skilltree.wrappers.ScaleReward": {"scale": 0.1}}]}
    with pytest.raises(ValueError, match=r"init_buffer with init_from 'walk': its env_wrapper \[\] differs from this arm's"):
        check_experiment(_with(experiment, "box", init_buffer=True, overrides=scaled), None, tmp_path)
    # A base that finished before it was asked to keep its buffer did not keep it
    plain = _with(replace(experiment, arms=experiment.arms[2:]), "walk", keep_buffer=False)
    run_experiment(plain, runs_dir=tmp_path, workers=1, progress_bar=False)
    with pytest.raises(ValueError, match=r"init_from 'walk' seed 0 finished without its replay_buffer.pkl .* delete"):
        check_experiment(_with(experiment, "box", init_buffer=True), None, tmp_path)
    buffered = _with(experiment, "box", init_buffer=True)
    with pytest.raises(RuntimeError, match=r"starts from walk seed 0 and its replay buffer, which that run did not keep"):
        run_one(buffered, buffered.arm("box"), 0, tmp_path)
    assert not run_dir(tmp_path, experiment, experiment.arm("box"), 0).exists()

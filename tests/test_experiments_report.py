import pytest

from sb3_skilltree.experiments import get_experiment
from sb3_skilltree.experiments.report import ratio_table


def fake_results(**arms):
    """Per arm, one finished run per seed with the given final obstacles_cleared (success = half of it)."""

    def run(seed, value):
        return {"seed": seed, "final": {"obstacles_cleared": value, "success": value / 2}}

    return {name: [run(seed, value) for seed, value in enumerate(values)] for name, values in arms.items()}


def test_ratio_table_divides_the_tree_by_every_flat_arm():
    steps = get_experiment("steps")
    table = ratio_table(steps, fake_results(tree=[2.0, 2.2, 2.4], ddpg=[0.0, 0.0, 0.0], ddpg_equal=[1.0, 1.1, 1.2]))
    assert table is not None
    lines = table.splitlines()
    assert lines[0] == "| ratio | seeds | obstacles cleared | success rate |"
    assert lines[2].startswith("| DQN over walk, jump / flat DDPG (meta budget) | 3 / 3 | inf (the flat arm scored 0) |")
    # 2.2 / 1.1 = 2 for both metrics; the interval brackets it
    equal = lines[3].split(" | ")
    assert equal[0] == "| DQN over walk, jump / flat DDPG (equal budget, skills counted)"
    for cell in equal[2:]:
        point, interval = cell.rstrip(" |").split("x ")
        low, high = (float(x) for x in interval.strip("[]").split(", "))
        assert float(point) == pytest.approx(2.0) and low <= 2.0 <= high


def test_ratio_table_waits_for_runs_and_skips_experiments_without_a_tree():
    table = ratio_table(get_experiment("steps_tall"), fake_results(tree=[1.0]))
    assert table is not None and table.splitlines()[2].endswith("| 1 / 0 | - | - |")
    assert ratio_table(get_experiment("walk"), fake_results(ddpg=[1.0], naf=[1.0])) is None

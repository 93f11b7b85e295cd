import pytest

from sb3_skilltree.__main__ import FORWARDED, main
from sb3_skilltree.experiments.__main__ import main as experiments_main
from sb3_skilltree.version import __version__


def test_version_exits_0_on_every_command_line(capsys):
    for entry, argv in ((main, ["--version"]), (experiments_main, ["--version"]), (main, ["experiments", "--version"])):
        with pytest.raises(SystemExit) as stop:
            entry(argv)
        assert stop.value.code == 0
        assert capsys.readouterr().out.strip() == f"sb3-skilltree {__version__}"


def test_help_lists_every_command_and_exits_0(capsys):
    with pytest.raises(SystemExit) as stop:
        main(["--help"])
    assert stop.value.code == 0
    out = capsys.readouterr().out
    assert all(command in out for command in ("demo", "train-tree", "courses", *FORWARDED))


def test_forwarded_commands_get_their_arguments_unchanged(capsys):
    assert main(["experiments", "list"]) == 0
    assert "steps_tall" in capsys.readouterr().out
    assert main(["experiments", "no_such_experiment"]) == 2
    assert "no_such_experiment" in capsys.readouterr().err
    assert main(["zoo", "fly"]) == 2


def test_a_missing_command_is_a_usage_error(capsys):
    with pytest.raises(SystemExit) as stop:
        main([])
    assert stop.value.code == 2
    assert "required" in capsys.readouterr().err

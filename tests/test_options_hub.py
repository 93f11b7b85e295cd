import sys

import pytest

from sb3_skilltree.common.paths import pretrained_skill
from sb3_skilltree.options import read_skill_metadata
from sb3_skilltree.options.hub import HubReference, check_repo_id, download_skill, is_hub_reference, model_card


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("hf://user/walker", HubReference("user/walker")),
        ("hf://user/walker/walk_v1.skill.pt", HubReference("user/walker", "walk_v1.skill.pt")),
        ("hf://user/walker/skills/walk.skill.pt@v1", HubReference("user/walker", "skills/walk.skill.pt", "v1")),
        ("hf://user/walker@main", HubReference("user/walker", None, "main")),
    ],
)
def test_hub_references_parse_and_print_back(text, expected):
    assert is_hub_reference(text) and HubReference.parse(text) == expected and str(expected) == text


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("hf://user", "hf://<namespace>/<repo>"),
        ("hf://user/walker@", "hf://<namespace>/<repo>"),
        ("hf://user/walker/model.zip", r"must end in \.skill\.pt"),
        ("hf://us er/walker", "repo_id must be"),
        ("user/walker", "starts with 'hf://'"),
    ],
)
def test_bad_hub_references_are_named(text, match):
    with pytest.raises(ValueError, match=match):
        HubReference.parse(text)


def test_repo_ids_are_checked():
    assert check_repo_id("a-b/c.d_e") == "a-b/c.d_e"
    with pytest.raises(ValueError, match="'<namespace>/<name>'"):
        check_repo_id("only-a-name")
    with pytest.raises(TypeError, match="must be a string"):
        check_repo_id(3)


def test_the_model_card_comes_from_the_skill_metadata():
    metadata = read_skill_metadata(pretrained_skill("jump_v1"))
    card = model_card(metadata, "user/jumper", "jump_v1.skill.pt")
    assert card.startswith("---\nlibrary_name: sb3-skilltree\ntags:\n")
    assert "- SkillTree-CheetahSteps-v1" in card and "# jump_v1" in card
    facts = metadata["skill"]["metadata"]
    for text in (
        "| algorithm | `DDPG` |",
        "| course | `SkillTree/CheetahSteps-v1` |",
        f"| training steps | `{facts['steps']}` |",
    ):
        assert text in card
    assert f"| low-level env steps | `{facts['low_level_steps']}` |" in card
    assert f"| success_rate | {facts['evaluation']['success_rate']:.3f} |" in card
    assert 'load_skill("hf://user/jumper/jump_v1.skill.pt")' in card


def test_without_the_hub_extra_the_error_names_it(monkeypatch):
    monkeypatch.setitem(sys.modules, "huggingface_hub", None)
    with pytest.raises(ImportError, match=r"pip install 'sb3-skilltree\[hub\]'"):
        download_skill("hf://user/walker")


huggingface_hub = pytest.importorskip("huggingface_hub")


@pytest.fixture
def hub(tmp_path, monkeypatch):
    """A local Hub on 127.0.0.1 that the real client talks to (no network)."""
    from tests.hub_server import LocalHub

    with LocalHub() as local:
        local.patch_client(monkeypatch, cache_dir=tmp_path / "hf-cache")
        yield local


def test_push_then_load_by_reference(hub, tmp_path):
    import numpy as np

    from sb3_skilltree import load_skill, push_skill

    url = push_skill(pretrained_skill("jump_v1"), "user/jumper", token="t")
    assert "user/jumper" in url
    files = hub.files("user/jumper")
    assert files["jump_v1.skill.pt"] == pretrained_skill("jump_v1").read_bytes()
    assert 'load_skill("hf://user/jumper/jump_v1.skill.pt")' in files["README.md"].decode()
    local, remote = load_skill(pretrained_skill("jump_v1")), load_skill("hf://user/jumper")
    obs = np.linspace(-1, 1, 27)
    assert remote.name == "jump_v1" and np.array_equal(remote.predict(obs)[0], local.predict(obs)[0])
    first = hub.head("user/jumper")
    push_skill(pretrained_skill("walk_v1"), "user/jumper", commit_message="a second skill")
    with pytest.raises(FileNotFoundError, match=r"holds 2 \.skill\.pt files"):
        load_skill("hf://user/jumper")  # which one? the reference must say
    assert load_skill("hf://user/jumper/walk_v1.skill.pt").name == "walk_v1"
    assert load_skill(f"hf://user/jumper@{first}").name == "jump_v1"  # the revision before the second push
    assert read_skill_metadata("hf://user/jumper/walk_v1.skill.pt")["skill"]["name"] == "walk_v1"


def test_missing_hub_repositories_files_and_non_skills_are_named(hub):
    from sb3_skilltree import load_skill

    with pytest.raises(FileNotFoundError, match="no Hub repository 'user/nothing'"):
        load_skill("hf://user/nothing")
    hub.create("user/other", files={"model.skill.pt": b"not a skill file", "README.md": b"hi"})
    with pytest.raises(FileNotFoundError, match=r"no file 'gone\.skill\.pt' in Hub repository 'user/other'"):
        load_skill("hf://user/other/gone.skill.pt")
    with pytest.raises(FileNotFoundError, match="no revision 'v9'"):
        load_skill("hf://user/other@v9")
    with pytest.raises(ValueError, match=r"hf://user/other \(downloaded to .*\): .*not a (readable )?skill file"):
        load_skill("hf://user/other")


def test_push_refuses_what_is_not_a_skill_before_uploading(hub, tmp_path):
    from sb3_skilltree import push_skill

    fake = tmp_path / "fake.skill.pt"
    fake.write_bytes(b"nope")
    with pytest.raises(ValueError, match=r"not a (readable )?skill file"):
        push_skill(fake, "user/fake")
    with pytest.raises(ValueError, match="repo_id must be"):
        push_skill(pretrained_skill("walk_v1"), "no-namespace")
    assert not any(path.startswith("/api/repos/create") for _, path in hub.requests)


def test_push_command(hub, capsys):
    from sb3_skilltree.__main__ import main

    assert main(["push", str(pretrained_skill("walk_v1")), "--repo-id", "user/walker", "--message", "walker"]) == 0
    assert "pushed" in capsys.readouterr().out and "walk_v1.skill.pt" in hub.files("user/walker")
    assert main(["push", str(pretrained_skill("walk_v1")), "--repo-id", "bad"]) == 2
    assert "repo_id must be" in capsys.readouterr().err

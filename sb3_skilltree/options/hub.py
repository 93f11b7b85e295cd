"""Skill files on the Hugging Face Hub: references, download, upload and the model card.

A Hub reference is ``hf://<namespace>/<repo>[/<file>.skill.pt][@<revision>]``; without a file name the repository
must hold exactly one ``.skill.pt``. :func:`~sb3_skilltree.options.skill_io.load_skill` takes one wherever it takes
a path, and :func:`~sb3_skilltree.options.skill_io.push_skill` uploads a skill file with a model card written from
its metadata (course, algorithm, budget, evaluation). The file itself is the same weights-plus-JSON file as on
disk, so loading it from the Hub runs no code either. Needs the ``hub`` extra (``huggingface_hub``); the endpoint
is the client's (``HF_ENDPOINT``) unless one is passed.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

HUB_SCHEME = "hf://"
HUB_HINT = "sharing skills on the Hugging Face Hub needs the hub extra: pip install 'sb3-skilltree[hub]' (huggingface_hub)"
SKILL_SUFFIX = ".skill.pt"
_REPO_ID = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]{0,95}/[A-Za-z0-9][A-Za-z0-9._-]{0,95}$")


def is_hub_reference(value: Any) -> bool:
    """Whether ``value`` is a string naming a Hub skill (``hf://...``)."""
    return isinstance(value, str) and value.startswith(HUB_SCHEME)


def check_repo_id(repo_id: Any) -> str:
    """``repo_id`` if it is ``<namespace>/<name>`` in the Hub's characters.

    :raises TypeError: not a string
    :raises ValueError: not of that form
    """
    if not isinstance(repo_id, str):
        raise TypeError(f"repo_id must be a string '<namespace>/<name>', got {type(repo_id).__name__}")
    if not _REPO_ID.match(repo_id) or ".." in repo_id:
        raise ValueError(f"repo_id must be '<namespace>/<name>' (letters, digits, '-', '_', '.'), got {repo_id!r}")
    return repo_id


@dataclass(frozen=True)
class HubReference:
    """A skill on the Hub.

    :param repo_id: ``<namespace>/<name>``
    :param filename: the ``.skill.pt`` in the repository (None: its only one)
    :param revision: a branch, tag or commit (None: the default branch)
    """

    repo_id: str
    filename: str | None = None
    revision: str | None = None

    @classmethod
    def parse(cls, text: str) -> HubReference:
        """Read ``hf://<namespace>/<repo>[/<file>.skill.pt][@<revision>]``.

        :raises ValueError: not of that form (naming it)
        """
        if not is_hub_reference(text):
            raise ValueError(f"a Hub reference starts with {HUB_SCHEME!r}, got {text!r}")
        body, _, revision = text[len(HUB_SCHEME) :].partition("@")
        parts = body.split("/")
        if len(parts) < 2 or (revision == "" and "@" in text):
            raise ValueError(f"a Hub reference is hf://<namespace>/<repo>[/<file>{SKILL_SUFFIX}][@<revision>], got {text!r}")
        filename = "/".join(parts[2:]) or None
        if filename is not None and not filename.endswith(SKILL_SUFFIX):
            raise ValueError(f"the file of Hub reference {text!r} must end in {SKILL_SUFFIX}, got {filename!r}")
        try:
            repo_id = check_repo_id("/".join(parts[:2]))
        except ValueError as error:
            raise ValueError(f"Hub reference {text!r}: {error}") from None
        return cls(repo_id, filename, revision or None)

    def __str__(self) -> str:
        file = f"/{self.filename}" if self.filename else ""
        return f"{HUB_SCHEME}{self.repo_id}{file}" + (f"@{self.revision}" if self.revision else "")


def _hub() -> Any:
    try:
        import huggingface_hub
        import huggingface_hub.errors  # a submodule the package does not import eagerly
    except ImportError as error:
        raise ImportError(f"{HUB_HINT} ({error})") from error
    return huggingface_hub


def download_skill(
    reference: str | HubReference, cache_dir: str | Path | None = None, token: str | None = None, endpoint: str | None = None
) -> Path:
    """Download a Hub skill file into the Hub cache and return its path.

    :param reference: ``hf://...`` or a parsed reference
    :param cache_dir: the cache folder (default: the client's, ``HF_HUB_CACHE``)
    :param token: a Hub token for private repositories (default: the client's)
    :param endpoint: the Hub's URL (default: the client's, ``HF_ENDPOINT``)
    :raises FileNotFoundError: no such repository, revision or file, or no single ``.skill.pt`` in the repository
    :raises ImportError: the hub extra is missing
    """
    ref = reference if isinstance(reference, HubReference) else HubReference.parse(reference)
    hub = _hub()
    errors = hub.errors
    api = hub.HfApi(endpoint=endpoint, token=token)
    try:
        filename = ref.filename
        if filename is None:
            found = [name for name in api.list_repo_files(ref.repo_id, revision=ref.revision) if name.endswith(SKILL_SUFFIX)]
            if len(found) != 1:
                raise FileNotFoundError(
                    f"{ref} names no file and the repository holds {len(found)} {SKILL_SUFFIX} files ({found}): "
                    f"name one, hf://{ref.repo_id}/<file>{SKILL_SUFFIX}"
                )
            filename = found[0]
        path = hub.hf_hub_download(
            ref.repo_id, filename, revision=ref.revision, cache_dir=cache_dir, token=token, endpoint=endpoint
        )
    except errors.RepositoryNotFoundError as error:
        raise FileNotFoundError(f"no Hub repository {ref.repo_id!r} (or no access to it) for {ref}") from error
    except errors.RevisionNotFoundError as error:
        raise FileNotFoundError(f"no revision {ref.revision!r} in Hub repository {ref.repo_id!r} for {ref}") from error
    except errors.EntryNotFoundError as error:
        raise FileNotFoundError(f"no file {filename!r} in Hub repository {ref.repo_id!r} for {ref}") from error
    return Path(path)


def model_card(metadata: Mapping[str, Any], repo_id: str, filename: str) -> str:
    """The README.md of a skill's repository, written from its metadata (``read_skill_metadata``).

    :param metadata: the skill file's metadata document (``skill`` tree and ``versions``)
    :param repo_id: the repository
    :param filename: the skill file's name in it
    """
    skill = metadata["skill"]
    facts = dict(skill.get("metadata") or {})
    course = facts.get("course")
    tags = ["reinforcement-learning", "stable-baselines3", "sb3-skilltree", *([course.replace("/", "-")] if course else [])]
    lines = ["---", "library_name: sb3-skilltree", "tags:", *[f"- {tag}" for tag in tags], "---", ""]
    kind = f"a meta-controller over {[child['name'] for child in skill['children']]}" if skill.get("children") else "a skill"
    lines += [
        f"# {skill['name']}",
        "",
        f"{kind.capitalize()} trained with {skill['algorithm']}, a skill file of sb3-skilltree.",
    ]
    rows = [
        ("algorithm", skill["algorithm"]),
        ("course", course),
        ("course kwargs", facts.get("env_kwargs")),
        ("training steps", facts.get("steps")),
        ("low-level env steps", facts.get("low_level_steps")),
        ("seed", facts.get("seed")),
        ("fine-tuned from", facts.get("init_from")),
        ("episodes start after the run-up of", (facts.get("start_from") or {}).get("skill")),
        ("training command", facts.get("training_command")),
        ("library versions", metadata.get("versions")),
    ]
    lines += ["", "| | |", "|---|---|", *[f"| {name} | `{value}` |" for name, value in rows if value is not None]]
    evaluation = facts.get("evaluation")
    if evaluation:
        lines += [
            "",
            f"## Evaluation ({evaluation.get('episodes')} deterministic episodes, seeds from {evaluation.get('seed')})",
        ]
        lines += ["", "| figure | value |", "|---|---|"]
        lines += [
            f"| {k} | {v:.3f} |" for k, v in evaluation.items() if k not in ("episodes", "seed") and isinstance(v, float)
        ]
    lines += [
        "",
        "## Usage",
        "",
        "```python",
        "from sb3_skilltree import load_skill",
        "",
        f'skill = load_skill("{HUB_SCHEME}{repo_id}/{filename}")  # weights plus JSON: loading runs no code',
        "action, _ = skill.predict(observation, deterministic=True)",
        "```",
        "",
    ]
    return "\n".join(lines)


def upload_skill_file(
    path: Path,
    repo_id: str,
    card: str,
    filename: str,
    token: str | None = None,
    private: bool = False,
    commit_message: str | None = None,
    endpoint: str | None = None,
) -> str:
    """Create ``repo_id`` if needed and commit the skill file and its card (README.md) in one commit.

    :return: the commit's URL
    :raises ImportError: the hub extra is missing
    """
    hub = _hub()
    api = hub.HfApi(endpoint=endpoint, token=token)
    api.create_repo(repo_id, private=private, exist_ok=True)
    operations = [
        hub.CommitOperationAdd(path_in_repo=filename, path_or_fileobj=str(path)),
        hub.CommitOperationAdd(path_in_repo="README.md", path_or_fileobj=card.encode()),
    ]
    info = api.create_commit(repo_id, operations, commit_message=commit_message or f"Upload {filename}")
    return str(info.commit_url)

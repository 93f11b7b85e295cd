"""Skill files that execute no code on load: tensors plus JSON metadata, read with ``torch.load(weights_only=True)``.

An SB3 ``.zip`` holds cloudpickled objects, so loading one runs whatever code it names. A skill file is one
``torch.save`` of a plain dict::

    {"format": "sb3-skilltree-skill", "format_version": 1,
     "metadata": "<JSON string>", "checksum": "<sha256 hex>", "tensors": {"<prefix><param>": Tensor, ...}}

The metadata describes a tree of skills (a leaf, or a meta-skill with ``children``): algorithm, policy alias and
constructor kwargs (classes by dotted name, resolved only from an allow-list), spaces, normalisation statistics,
``max_steps``/``option_steps`` and user facts (training command, seed, ...). The checksum covers the metadata
string and every tensor's name, dtype, shape and bytes.

Only the network that acts is stored (:data:`ACTING_MODULES`: the actor of DDPG/TD3/SAC, DQN's ``q_net``, NAF's
``naf_net``), about a quarter of a DDPG policy: a loaded skill's critics and target networks are freshly initialised
and unused, since a skill only predicts. To fine-tune a skill, start from the SB3 ``.zip`` it was exported from.
"""

from __future__ import annotations

import hashlib
import json
import pickle
import warnings
import zipfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import stable_baselines3
import torch as th
from stable_baselines3.common.policies import BasePolicy

from sb3_skilltree.common.algorithms import algorithm_class
from sb3_skilltree.options.hub import (
    SKILL_SUFFIX,
    check_repo_id,
    download_skill,
    is_hub_reference,
    model_card,
    upload_skill_file,
)
from sb3_skilltree.options.kwargs_json import SKIPPED_POLICY_KWARGS, decode_kwarg, encode_kwarg
from sb3_skilltree.options.normalization import ObsNormalization
from sb3_skilltree.options.skill import Skill, TerminationSpec
from sb3_skilltree.options.terminations import Termination, make_termination
from sb3_skilltree.options.space_json import space_from_json, space_to_json

FORMAT = "sb3-skilltree-skill"
FORMAT_VERSION = 1

# The modules of each algorithm's policy that act (``predict``): a skill file stores only these. Critics, target
# networks and twin networks are for training, which a frozen skill never does (fine-tune from the SB3 ``.zip``).
ACTING_MODULES: dict[str, tuple[str, ...]] = {
    "TD3": ("actor",),
    "DDPG": ("actor",),
    "SAC": ("actor",),
    "DQN": ("q_net",),
    "NAF": ("naf_net",),
}


def _policy_alias(algorithm: str, policy: BasePolicy) -> str:
    aliases = algorithm_class(algorithm).policy_aliases
    for alias, cls in aliases.items():
        if cls is type(policy):
            return alias
    raise TypeError(f"Policy class {type(policy).__name__} is not one of {algorithm}'s policy aliases {sorted(aliases)}")


def _node(skill: Skill, prefix: str, tensors: dict[str, th.Tensor]) -> dict[str, Any]:
    policy = skill.policy
    params = policy._get_constructor_parameters()
    kwargs = {k: encode_kwarg(v, k) for k, v in params.items() if k not in SKIPPED_POLICY_KWARGS}
    acting = ACTING_MODULES.get(skill.algorithm)
    for key, tensor in policy.state_dict().items():
        if acting is None or key.split(".", 1)[0] in acting:
            tensors[prefix + key] = tensor.detach().cpu().clone()
    node: dict[str, Any] = {
        "name": skill.name,
        "max_steps": skill.max_steps,
        "algorithm": skill.algorithm,
        "policy": _policy_alias(skill.algorithm, policy),
        "policy_kwargs": kwargs,
        "observation_space": space_to_json(policy.observation_space),
        "action_space": space_to_json(policy.action_space),
        "normalization": None if skill.normalization is None else skill.normalization.to_dict(),
        "termination": _termination_entry(skill.termination),
        "tensor_prefix": prefix,
        "stored_modules": None if acting is None else list(acting),
        "metadata": skill.metadata,
    }
    if skill.children is not None:
        node["option_steps"] = skill.option_steps
        node["include_last_skill"] = skill.include_last_skill
        node["observation_extras"] = list(skill.observation_extras)
        node["children"] = [_node(child, f"{prefix}children.{i}.", tensors) for i, child in enumerate(skill.children)]
    return node


def _termination_entry(termination: Any) -> dict[str, Any] | str | None:
    """A registered condition as its data; a predicate in code as its name only (it is not stored)."""
    if termination is None:
        return None
    if isinstance(termination, Termination):
        return termination.to_dict()
    return _callable_name(termination)


def _callable_name(fn: Any) -> str:
    return f"{getattr(fn, '__module__', '?')}.{getattr(fn, '__qualname__', type(fn).__qualname__)}"


def _checksum(metadata: str, tensors: Mapping[str, th.Tensor]) -> str:
    digest = hashlib.sha256(metadata.encode())
    for key in sorted(tensors):
        tensor = tensors[key].detach().cpu().contiguous()
        digest.update(f"\0{key}\0{tensor.dtype}\0{tuple(tensor.shape)}\0".encode())
        digest.update(tensor.reshape(-1).view(th.uint8).numpy().tobytes())
    return digest.hexdigest()


def save_skill(skill: Skill, path: str | Path, **metadata: Any) -> Path:
    """
    Write a skill (and, for a meta-skill, its whole subtree) to a file that loads without running code.

    :param skill: The skill to save
    :param path: Destination file (conventionally ``*.skill.pt``)
    :param metadata: JSON-able facts to keep with it (e.g. ``training_command="..."``, ``seed=0``), merged over
        ``skill.metadata``
    :return: The path written
    """
    if not isinstance(skill, Skill):
        raise TypeError(f"save_skill needs a Skill, got {type(skill).__name__}")
    extra = {**skill.metadata, **metadata}
    try:
        json.dumps(extra, allow_nan=False)
    except (TypeError, ValueError) as err:
        raise TypeError(f"Skill metadata must be JSON-able: {err}") from err
    tensors: dict[str, th.Tensor] = {}
    tree = _node(skill, "", tensors)
    tree["metadata"] = extra
    document = {
        "skill": tree,
        "versions": {"stable_baselines3": stable_baselines3.__version__, "torch": th.__version__},
    }
    metadata_json = json.dumps(document, sort_keys=True, allow_nan=False)
    payload = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "metadata": metadata_json,
        "checksum": _checksum(metadata_json, tensors),
        "tensors": tensors,
    }
    path = Path(path)
    th.save(payload, path)
    return path


def _read_payload(path: Path) -> dict[str, Any]:
    if not path.is_file():
        raise FileNotFoundError(f"No skill file at {path}")
    try:
        payload = th.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as err:
        raise ValueError(
            f"Refused to load {path}: it holds objects other than tensors and plain containers (a pickle payload "
            f"that could run code), so it is not a skill file. Details: {err}"
        ) from err
    except Exception as err:  # torch raises RuntimeError/EOFError/zipfile errors for damaged archives
        if _looks_like_sb3_zip(path):
            raise ValueError(
                f"{path} is an SB3 model archive (.zip with cloudpickled objects), not a skill file: load it with "
                "the algorithm's .load() in a trusted setting, wrap it in Skill(...) and save it with save_skill"
            ) from err
        raise ValueError(f"{path} is not a readable skill file (truncated or corrupt?): {type(err).__name__}: {err}") from err
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        found = payload.get("format") if isinstance(payload, dict) else type(payload).__name__
        raise ValueError(f"{path} is not a skill file: expected format {FORMAT!r}, found {found!r}")
    version = payload.get("format_version")
    if version != FORMAT_VERSION:
        raise ValueError(
            f"{path} has skill file format version {version!r}; this version of sb3_skilltree reads {FORMAT_VERSION}"
        )
    tensors, metadata_json, checksum = payload.get("tensors"), payload.get("metadata"), payload.get("checksum")
    if not isinstance(tensors, dict) or not isinstance(metadata_json, str) or not isinstance(checksum, str):
        raise ValueError(f"{path} is a malformed skill file (needs tensors, metadata and checksum)")
    if not all(isinstance(k, str) and isinstance(v, th.Tensor) for k, v in tensors.items()):
        raise ValueError(f"{path} is a malformed skill file (tensors must map names to tensors)")
    actual = _checksum(metadata_json, tensors)
    if actual != checksum:
        raise ValueError(
            f"{path} failed its checksum (stored {checksum[:16]}..., computed {actual[:16]}...): the file was modified"
        )
    return payload


def _looks_like_sb3_zip(path: Path) -> bool:
    try:
        with zipfile.ZipFile(path) as archive:
            names = set(archive.namelist())
    except (zipfile.BadZipFile, OSError):
        return False
    return "data" in names and "policy.pth" in names


def _payload(path: str | Path) -> tuple[dict[str, Any], str]:
    """The verified payload of a local file or a Hub reference (downloaded first), and how to name it in errors."""
    if is_hub_reference(path):
        local = download_skill(str(path))
        try:
            return _read_payload(local), str(path)
        except ValueError as err:
            raise ValueError(f"{path} (downloaded to {local}): {err}") from err
    return _read_payload(Path(path)), str(path)


def read_skill_metadata(path: str | Path) -> dict[str, Any]:
    """
    Read and verify a skill file's metadata without building any network.

    :param path: Skill file, or a Hub reference ``hf://<namespace>/<repo>[/<file>.skill.pt][@<revision>]``
    :return: The metadata document (``skill`` tree and library ``versions``)
    """
    return json.loads(_payload(path)[0]["metadata"])


def push_skill(
    path: str | Path,
    repo_id: str,
    token: str | None = None,
    private: bool = False,
    commit_message: str | None = None,
    endpoint: str | None = None,
) -> str:
    """
    Upload a skill file to the Hugging Face Hub with a model card written from its metadata (course, algorithm,
    budget, evaluation), in one commit; the repository is created if needed. Needs the ``hub`` extra.

    :param path: Skill file (checked before anything is uploaded)
    :param repo_id: ``<namespace>/<name>``
    :param token: Hub token (default: the client's login or ``HF_TOKEN``)
    :param private: create the repository private
    :param commit_message: the commit's message (default: ``Upload <file>``)
    :param endpoint: the Hub's URL (default: the client's, ``HF_ENDPOINT``)
    :return: The commit's URL; load it back with ``load_skill("hf://<repo_id>/<file>")``
    :raises ValueError: not a skill file, or a malformed ``repo_id``
    """
    repo_id = check_repo_id(repo_id)
    path = Path(path)
    metadata = read_skill_metadata(path)
    filename = path.name if path.name.endswith(SKILL_SUFFIX) else f"{metadata['skill']['name']}{SKILL_SUFFIX}"
    card = model_card(metadata, repo_id, filename)
    return upload_skill_file(path, repo_id, card, filename, token, private, commit_message, endpoint)


def read_low_level_steps(path: str | Path) -> int:
    """
    :param path: Skill file
    :return: The low-level training steps recorded in its metadata (0 when it records none)
    """
    return int(read_skill_metadata(path)["skill"]["metadata"].get("low_level_steps", 0))


def _build(
    node: Mapping[str, Any],
    tensors: Mapping[str, th.Tensor],
    terminations: Mapping[str, TerminationSpec],
    device: th.device | str,
) -> Skill:
    algorithm = node["algorithm"]
    policy_cls: type[BasePolicy] = algorithm_class(algorithm).policy_aliases[node["policy"]]
    kwargs = {k: decode_kwarg(v) for k, v in node["policy_kwargs"].items()}
    obs_space, action_space = space_from_json(node["observation_space"]), space_from_json(node["action_space"])
    policy = policy_cls(
        observation_space=obs_space, action_space=action_space, lr_schedule=BasePolicy._dummy_schedule, **kwargs
    )
    prefix = node["tensor_prefix"]
    own = {
        k[len(prefix) :]: v
        for k, v in tensors.items()
        if k.startswith(prefix) and not k[len(prefix) :].startswith("children.")
    }
    missing, unexpected = policy.load_state_dict(own, strict=False)
    stored = node.get("stored_modules")  # None (or absent, in older files): the file has every module's weights
    if stored is not None:  # the training-only modules were left out on purpose; the acting ones must all be there
        missing = [key for key in missing if key.split(".", 1)[0] in stored]
    if missing or unexpected:
        raise ValueError(f"Skill {node['name']!r}: weights do not fit its policy (missing {missing}, unexpected {unexpected})")
    policy.to(device)
    name = node["name"]
    stored = node.get("termination")
    termination: Any = terminations.get(name)
    if termination is None and isinstance(stored, Mapping):  # a registered condition, stored as data
        try:
            termination = make_termination(stored)
        except (TypeError, ValueError) as error:
            raise ValueError(f"Skill {name!r}: its stored termination {stored!r} cannot be restored: {error}") from None
    elif termination is None and stored is not None:
        warnings.warn(
            f"Skill {name!r} was saved with termination predicate {stored!r}; predicates are code and "
            f"are not stored: pass load_skill(..., terminations={{{name!r}: fn}})",
            stacklevel=3,
        )
    norm = node.get("normalization")
    children = None
    if "children" in node:
        children = [_build(child, tensors, terminations, device) for child in node["children"]]
    return Skill(
        policy,
        name,
        int(node["max_steps"]),
        termination,
        normalization=None if norm is None else ObsNormalization(**norm),
        children=children,
        option_steps=node.get("option_steps"),
        include_last_skill=bool(node.get("include_last_skill", False)),
        observation_extras=tuple(node.get("observation_extras", ())),
        algorithm=algorithm,
        metadata=node.get("metadata") or {},
    )


def _names(node: Mapping[str, Any]) -> list[str]:
    """The skill names of a stored tree, depth first."""
    return [str(node.get("name"))] + [name for child in node.get("children", ()) for name in _names(child)]


def load_skill(
    path: str | Path,
    terminations: Mapping[str, TerminationSpec] | None = None,
    device: th.device | str = "cpu",
) -> Skill:
    """
    Load a skill file written by ``save_skill``. Nothing in the file is executed: it is read with
    ``torch.load(weights_only=True)``, its checksum is verified and the policy is rebuilt from the algorithm's
    ``policy_aliases``.

    :param path: Skill file, or a Hub reference ``hf://<namespace>/<repo>[/<file>.skill.pt][@<revision>]``
        (downloaded into the Hub cache first; the ``hub`` extra)
    :param terminations: Termination conditions to attach, by skill name (anywhere in the tree), over the ones the
        file stores: registered conditions (or their names or mappings) or predicates in code, which files do not
        store
    :param device: Device for the rebuilt policies
    :return: The skill, acting like the one saved
    :raises ValueError: for a file that is not a skill file, has another format version, is truncated,
        was modified or holds a pickle payload; for ``terminations`` naming no skill of the file, or an unknown
        condition name or parameter (in the file or in ``terminations``)
    :raises FileNotFoundError: no such file, or no such Hub repository, revision or file
    """
    payload, path = _payload(path)
    try:
        tree = json.loads(payload["metadata"])["skill"]
    except (ValueError, KeyError, TypeError) as err:
        raise ValueError(f"{path} has unreadable skill metadata: {err}") from err
    tensors: dict[str, th.Tensor] = payload["tensors"]
    names = _names(tree)
    unknown = sorted(set(terminations or {}) - set(names))
    if unknown:
        raise ValueError(f"load_skill terminations name {unknown[0]!r}, no skill of {path}; its skills: {names}")
    try:
        return _build(tree, tensors, dict(terminations or {}), device)
    except KeyError as err:
        raise ValueError(f"{path} is a malformed skill file: metadata lacks {err}") from err


__all__ = [
    "FORMAT",
    "FORMAT_VERSION",
    "load_skill",
    "push_skill",
    "read_skill_metadata",
    "save_skill",
    "space_from_json",
    "space_to_json",
]

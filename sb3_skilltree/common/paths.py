"""Where the package's data lives: the one place that knows the repository's layout.

The shipped skills are package data (``sb3_skilltree/pretrained/``). The rl-zoo3 hyperparameter files and the tree
specs sit at the top of the repository (``zoo_hyperparams/``, ``trees/``), as the design puts them; an installed
package may also carry them inside itself (``sb3_skilltree/zoo_hyperparams/``, ``sb3_skilltree/trees/``), which is
looked at first. Everything else in the package asks this module, so moving a folder changes one file.
"""

from __future__ import annotations

from pathlib import Path

PACKAGE_DIR = Path(__file__).resolve().parents[1]
REPOSITORY_DIR = PACKAGE_DIR.parent
#: The shipped skill files (``<name>.skill.pt``).
PRETRAINED = PACKAGE_DIR / "pretrained"


def data_dir(name: str) -> Path:
    """The folder of the package's ``name`` data (``"zoo_hyperparams"`` or ``"trees"``).

    :param name: the folder's name
    :return: ``sb3_skilltree/<name>`` if the install carries it, else ``<repository>/<name>``
    :raises FileNotFoundError: neither exists (naming both places)
    """
    for candidate in (PACKAGE_DIR / name, REPOSITORY_DIR / name):
        if candidate.is_dir():
            return candidate
    raise FileNotFoundError(f"the package's {name!r} folder is missing: looked in {PACKAGE_DIR} and {REPOSITORY_DIR}")


def zoo_hyperparams_dir() -> Path:
    """The folder of the rl-zoo3 hyperparameter files (``<algorithm>.yml``)."""
    return data_dir("zoo_hyperparams")


def hyperparams_file(name: str) -> Path:
    """A shipped hyperparameter file by name: ``"ddpg"`` (or ``"ddpg.yml"``) is ``zoo_hyperparams/ddpg.yml``.

    :param name: the file's name, with or without ``.yml``
    :raises FileNotFoundError: no such file (naming the files there are)
    """
    folder = zoo_hyperparams_dir()
    path = folder / (name if name.endswith((".yml", ".yaml")) else f"{name}.yml")
    if not path.is_file():
        available = sorted(p.stem for p in folder.glob("*.yml"))
        raise FileNotFoundError(f"no hyperparameter file {name!r} in {folder}; available: {available}")
    return path


def pretrained_skill(name: str) -> Path:
    """A shipped skill file by name: ``"walk"`` is ``sb3_skilltree/pretrained/walk.skill.pt``.

    :param name: the skill's name
    :raises FileNotFoundError: no such skill (naming the shipped ones)
    """
    path = PRETRAINED / f"{name}.skill.pt"
    if not path.is_file():
        available = sorted(p.name.removesuffix(".skill.pt") for p in PRETRAINED.glob("*.skill.pt"))
        raise FileNotFoundError(f"no shipped skill {name!r} in {PRETRAINED}; available: {available}")
    return path

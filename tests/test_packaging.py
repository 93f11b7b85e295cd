"""The package list in pyproject.toml covers every package in the source tree, and the data folders ship inside it."""

import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_every_source_package_is_listed():
    setuptools = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    found = {".".join(path.parent.relative_to(ROOT).parts) for path in (ROOT / "sb3_skilltree").rglob("__init__.py")}
    mapped = set(setuptools["package-dir"])
    assert set(setuptools["packages"]) == found | mapped | {"sb3_skilltree.pretrained"}  # the shipped skills: data
    assert setuptools["package-data"]["sb3_skilltree.pretrained"] == ["*.skill.pt"]
    # The mapped data packages are the top-level folders the design keeps, with their YAML as package data.
    assert setuptools["package-dir"] == {"sb3_skilltree.zoo_hyperparams": "zoo_hyperparams", "sb3_skilltree.trees": "trees"}
    for package, folder in setuptools["package-dir"].items():
        assert setuptools["package-data"][package] == ["*.yml"] and any((ROOT / folder).glob("*.yml"))

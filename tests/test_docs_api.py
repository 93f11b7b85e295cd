"""Every public module of the package has its page in the API reference (docs/api, built by ``make docs``).

Read from the files alone: neither Sphinx nor the package is imported.
"""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE_DIR = ROOT / "sb3_skilltree"
API_DIR = ROOT / "docs" / "api"
AUTOMODULE = re.compile(r"^\.\. automodule:: (\S+)\s*$", re.MULTILINE)


def public_modules() -> set[str]:
    """The package's modules and packages with no part starting with an underscore (``__init__`` names its package;
    ``__main__`` is a command, not an API)."""
    modules = set()
    for path in PACKAGE_DIR.rglob("*.py"):
        parts = path.relative_to(ROOT).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        if not any(part.startswith("_") for part in parts):
            modules.add(".".join(parts))
    return modules


def documented_modules() -> list[str]:
    return [name for page in sorted(API_DIR.glob("*.rst")) for name in AUTOMODULE.findall(page.read_text())]


def test_the_public_modules_are_found():
    modules = public_modules()
    assert {"sb3_skilltree", "sb3_skilltree.envs.course", "sb3_skilltree.naf.naf", "sb3_skilltree.zoo.manager"} <= modules
    assert not {"sb3_skilltree.__main__", "sb3_skilltree.zoo.__main__", "sb3_skilltree.experiments.__main__"} & modules


def test_every_public_module_has_one_automodule():
    documented = documented_modules()
    assert sorted(set(public_modules()) - set(documented)) == [], "add these modules to a page under docs/api"
    assert sorted(set(documented) - public_modules()) == [], "these pages name modules that do not exist"
    assert sorted(name for name in set(documented) if documented.count(name) > 1) == [], "each module on one page only"


def test_every_page_is_in_the_index():
    index = (API_DIR / "index.rst").read_text()
    toctree = set(re.findall(r"^   (\w+)\s*$", index, re.MULTILINE))
    assert toctree == {page.stem for page in API_DIR.glob("*.rst")} - {"index"}

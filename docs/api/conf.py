"""Sphinx configuration of the API reference, built from the docstrings: ``make docs`` (warnings are errors)."""

import sys
from pathlib import Path

# Document the source tree this file belongs to, not whichever copy of the package is installed.
ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from sb3_skilltree.version import __version__  # noqa: E402

project = "sb3-skilltree"
author = "sb3-skilltree contributors"
copyright = "2026, sb3-skilltree contributors"
version = release = __version__

# No intersphinx: the build needs no network (CI has none), and -W would fail on an unreachable inventory.
extensions = ["sphinx.ext.autodoc", "sphinx.ext.viewcode"]

# Optional extras that a module imports at module level (sb3_skilltree.zoo.manager): mocked, so the reference builds
# with the `docs` extra alone, and the same whether or not the `zoo` extra is installed.
autodoc_mock_imports = ["optuna", "rl_zoo3"]
# Each object is documented once, in the module that defines it: a package's re-exports (its __all__) are not
# repeated on the package's page.
autodoc_default_options = {
    "members": True,
    "undoc-members": True,
    "show-inheritance": True,
    "ignore-module-all": True,
    "member-order": "bysource",
}
autodoc_class_signature = "mixed"
autodoc_typehints = "signature"

html_theme = "sphinx_rtd_theme"
html_title = f"sb3-skilltree {release} API"

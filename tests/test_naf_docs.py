"""docs/naf.md's parameter tables are generated from the docstrings of NAF and NAFPolicy, and checked here.

``UPDATE_DOCS=1 python -m pytest tests/test_naf_docs.py`` rewrites the tables between the markers.
"""

import inspect
import os
import re
from pathlib import Path

import pytest

from sb3_skilltree.naf import NAF
from sb3_skilltree.naf.policies import MultiInputPolicy, NAFPolicy

DOC = Path(__file__).resolve().parents[1] / "docs" / "naf.md"
BEGIN, END = "<!-- BEGIN parameters", "<!-- END parameters -->"
#: What the algorithm passes to the policy itself (not policy kwargs)
POLICY_FROM_ALGORITHM = ("observation_space", "action_space", "lr_schedule")


def docstring_params(cls: type) -> dict[str, str]:
    """
    :param cls: A class with an SB3-style docstring
    :return: Its ``:param name: text`` entries (continuation lines joined), in order
    """
    params: dict[str, str] = {}
    name = None
    for line in inspect.cleandoc(cls.__doc__ or "").splitlines():
        match = re.match(r":param (\w+):\s*(.*)", line)
        if match:
            name = match.group(1)
            params[name] = match.group(2)
        elif line.startswith(":"):
            name = None
        elif name is not None and line.strip():
            params[name] += " " + line.strip()
    return params


def signature_params(cls: type) -> dict[str, inspect.Parameter]:
    return {name: p for name, p in inspect.signature(cls.__init__).parameters.items() if name != "self"}


def table(cls: type, skip: tuple[str, ...] = ()) -> list[str]:
    """
    :param cls: NAF or NAFPolicy
    :param skip: Parameters left out of the table
    :return: The markdown table of its parameters: name, default and the docstring's text
    """
    docs, signature = docstring_params(cls), signature_params(cls)
    rows = ["| parameter | default | description |", "|---|---|---|"]
    for name, parameter in signature.items():
        if name in skip:
            continue
        default = "" if parameter.default is inspect.Parameter.empty else f"`{parameter.default!r}`"
        text = docs[name].replace("``", "`").replace("|", "\\|")
        rows.append(f"| `{name}` | {default} | {text} |")
    return rows


def generated() -> str:
    lines = [
        BEGIN + " (generated from the docstrings by tests/test_naf_docs.py; UPDATE_DOCS=1 rewrites it) -->",
        "",
        "### `NAF(...)`",
        "",
        *table(NAF),
        "",
        "### `policy_kwargs` (`MlpPolicy` = `NAFPolicy`, `MultiInputPolicy`)",
        "",
        "The algorithm passes " + ", ".join(f"`{name}`" for name in POLICY_FROM_ALGORITHM) + " itself.",
        "",
        *table(NAFPolicy, skip=POLICY_FROM_ALGORITHM),
        "",
        END,
    ]
    return "\n".join(lines)


@pytest.mark.parametrize("cls", [NAF, NAFPolicy, MultiInputPolicy])
def test_every_parameter_has_a_docstring_entry_and_every_entry_a_parameter(cls: type) -> None:
    assert list(docstring_params(cls)) == list(signature_params(cls))


def test_naf_md_parameter_tables_are_the_docstrings() -> None:
    text = DOC.read_text()
    start, end = text.index(BEGIN), text.index(END) + len(END)
    if os.environ.get("UPDATE_DOCS"):
        DOC.write_text(text[:start] + generated() + text[end:])
        text = DOC.read_text()
        start, end = text.index(BEGIN), text.index(END) + len(END)
    assert text[start:end] == generated(), "docs/naf.md's tables differ from the docstrings: rerun with UPDATE_DOCS=1"
    # and the rows name exactly the parameters that exist
    rows = set(re.findall(r"^\| `(\w+)` \|", text[start:end], flags=re.MULTILINE))
    assert rows == set(signature_params(NAF)) | (set(signature_params(NAFPolicy)) - set(POLICY_FROM_ALGORITHM))


def test_naf_md_names_no_removed_option() -> None:
    from sb3_skilltree.naf.network import REMOVED_OPTIONS

    text = DOC.read_text()
    for name in [*REMOVED_OPTIONS, "renorm", "BatchRenorm1d"]:
        for line in text.splitlines():
            assert name not in line or "removed" in line, f"docs/naf.md names {name!r} outside a removal note: {line}"

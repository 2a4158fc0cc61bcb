"""The README keeps its promises: the two commands first, a generated tag table, the example."""

from __future__ import annotations

import re
from pathlib import Path

from plc_runtime.image.tagtable import to_markdown
from plc_runtime.project.loader import load

REPO = Path(__file__).resolve().parent.parent
README = (REPO / "README.md").read_text()


def test_starts_with_the_two_commands() -> None:
    blocks = re.findall(r"```bash\n(.*?)\n```", README, re.S)
    assert blocks[0] == 'pip install -e ".[test]" && plc-runtime run'
    assert blocks[1] == "pytest"
    assert README.index(blocks[0]) < 200


def test_tag_table_is_generated_from_the_default_project() -> None:
    table = README.split("<!-- tags:begin -->\n")[1].split("<!-- tags:end -->")[0]
    expected = to_markdown(load(REPO / "hmi_tags.yaml").user_tags)
    assert table == expected, "regenerate with: plc-runtime tags --format md --user-only"


def test_testing_example_is_the_test_file() -> None:
    example = re.search(r"```python\n(from plc_runtime.testing import PlcHarness\n.*?)```",
                        README, re.S)
    assert example is not None
    test_file = (REPO / "tests" / "test_readme_example.py").read_text()
    body = example.group(1).strip().splitlines()
    for line in body:
        assert line in test_file.splitlines(), f"README example line not in the test: {line!r}"


def test_modbus_map_is_the_generated_full_table() -> None:
    section = README.split("### The map of the default project")[1].split("### ")[0]
    expected = to_markdown(load(REPO / "hmi_tags.yaml").tags)
    assert expected in section, "regenerate with: plc-runtime tags --format md"

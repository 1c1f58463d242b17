"""The Python examples of README.md and python/README.md run as written."""

import pathlib
import re

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


def blocks(path):
    return re.findall(r"```python\n(.*?)```", path.read_text(), flags=re.S)


@pytest.mark.parametrize("readme", ["README.md", "python/README.md"])
def test_readme_examples_run(readme):
    found = blocks(ROOT / readme)
    assert found, f"{readme} has no python example"
    for code in found:
        exec(compile(code, readme, "exec"), {})

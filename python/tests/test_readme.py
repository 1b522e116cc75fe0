"""The README's Python example runs as printed (its section '## Python')."""

import contextlib
import io
import pathlib
import re

README = pathlib.Path(__file__).resolve().parents[2] / "README.md"


def test_the_readme_example_runs():
    section = README.read_text().split("\n## Python\n", 1)[1].split("\n## ", 1)[0]
    blocks = re.findall(r"```python\n(.*?)```", section, re.S)
    assert len(blocks) == 1
    out = io.StringIO()
    scope = {}
    with contextlib.redirect_stdout(out):
        exec(compile(blocks[0], str(README), "exec"), scope)
    assert scope["plan"].feasible
    assert scope["record"]["error"] is None and scope["record"]["metrics"]["success"]
    assert out.getvalue().splitlines()[0].startswith("feasible")

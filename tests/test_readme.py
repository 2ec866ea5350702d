"""The README's Python example runs as written."""

from __future__ import annotations

import pathlib
import re

README = pathlib.Path(__file__).resolve().parents[1] / "README.md"


def test_readme_python_blocks_run():
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(encoding="utf-8"), re.DOTALL)
    assert blocks, "the README has no Python example"
    for code in blocks:
        exec(compile(code, str(README), "exec"), {"__name__": "readme"})  # noqa: S102 (running the docs is the test)


def test_readme_starts_with_the_two_commands_ci_runs():
    lines = README.read_text(encoding="utf-8").splitlines()
    cmds = [ln.split("#")[0].strip() for ln in lines[:6] if ln.startswith("pip install")]
    assert cmds == ["pip install . && partdiff demo", "pip install '.[test]' && pytest"]
    ci = (README.parent / ".ci" / "run").read_text()
    assert "pip install '.[test]' && pytest" in ci

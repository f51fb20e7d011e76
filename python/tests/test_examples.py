"""The Python examples of README.md and docs/guide/python.md run (matplotlib stubbed out, the
Ray ones only where Ray is installed)."""

import importlib.util
import pathlib
import re
import sys
import types

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
PAGES = [ROOT / "README.md", ROOT / "docs" / "guide" / "python.md"]
BLOCKS = [
    pytest.param(code, id=f"{page.name}:{n}")
    for page in PAGES
    for n, code in enumerate(re.findall(r"```python\n(.*?)```", page.read_text(), re.S))
]


class _Anything(types.ModuleType):
    """A module whose every attribute is a function that does nothing."""

    def __getattr__(self, name):
        return lambda *args, **kwargs: None


@pytest.mark.parametrize("code", BLOCKS)
def test_example_runs(code, monkeypatch):
    if "ray" in code and importlib.util.find_spec("ray") is None:
        pytest.skip("Ray is not installed")
    plt = _Anything("matplotlib.pyplot")
    monkeypatch.setitem(sys.modules, "matplotlib", types.ModuleType("matplotlib"))
    monkeypatch.setitem(sys.modules, "matplotlib.pyplot", plt)
    sys.modules["matplotlib"].pyplot = plt
    monkeypatch.chdir(ROOT)
    exec(compile(code, "<example>", "exec"), {})
    if "ray" in code:
        import ray

        ray.shutdown()

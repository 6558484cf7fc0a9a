"""Import a script of examples/ as a module (the tests run reduced versions of them)."""

import importlib.util
import pathlib


def load_example(name: str):
    """The module ``examples/<name>.py``, executed without running its ``main``."""
    path = pathlib.Path(__file__).parents[1] / "examples" / f"{name}.py"
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod

"""Plain-Python tests: the native module (built in the build tree, on PYTHONPATH) and the add-on's
modules that need no bpy, imported as the package `spacetime_sketch` from addon/."""

import importlib.util
import os
import sys

import pytest

SOURCE = os.environ.get("STS_SOURCE_DIR") or os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def _load_addon_package():
    if "spacetime_sketch" in sys.modules:
        return sys.modules["spacetime_sketch"]
    addon = os.path.join(SOURCE, "addon")
    spec = importlib.util.spec_from_file_location("spacetime_sketch", os.path.join(addon, "__init__.py"),
                                                  submodule_search_locations=[addon])
    module = importlib.util.module_from_spec(spec)
    sys.modules["spacetime_sketch"] = module
    spec.loader.exec_module(module)
    return module


_load_addon_package()


@pytest.fixture
def strokes_dir():
    return os.path.join(SOURCE, "tests", "data", "strokes")

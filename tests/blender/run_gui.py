# Runs one test file with pytest inside Blender's full GUI (under Xvfb), once the window is up:
#   xvfb-run -a blender -P tests/blender/run_gui.py -- tests/blender/gui_test_x.py
# For what background mode lacks: the undo stack, the sidebar panel in a real 3D view.
#
# pytest runs inside one timer callback, so Blender neither redraws nor reads input while the tests
# run. A test file that needs the event loop (screenshots of what Blender drew, xdotool's clicks and
# keys) defines live(): a generator run first, step by step from timers; each `yield SECONDS` hands
# the event loop that long. It keeps what it saw for the tests, which check it afterwards.
#
# Nothing waits a fixed time for Blender: the splash is turned off before Blender would open it (it
# would cover the window, late in 4.3 on a loaded machine), and the tests start once the window is
# up and drawn (gui_util.ready).
import importlib
import os
import sys
import traceback

import bpy

args = sys.argv[sys.argv.index("--") + 1:]
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
# (this script runs before Blender opens its splash, which then stays closed; nothing saves it)
bpy.context.preferences.view.show_splash = False


def _leave(rc):
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(int(rc))


def _run():
    import pytest
    try:
        rc = pytest.main(["-q", "-p", "no:cacheprovider", "-o", "console_output_style=classic", *args])
    except BaseException:  # report anything and leave: a GUI left open would hang the test
        traceback.print_exc()
        rc = 1
    _leave(rc)


def _start():
    """The test files' live() generators, one after the other, then pytest (the same modules: pytest
    imports them from sys.modules)."""
    import gui_util
    steps = [gui_util.ready]  # (first: the window up and drawn)
    for path in (a for a in args if a.endswith(".py") and os.path.isfile(a)):
        directory, name = os.path.split(os.path.abspath(path))
        if directory not in sys.path:
            sys.path.insert(0, directory)
        try:
            module = importlib.import_module(os.path.splitext(name)[0])
        except BaseException:
            traceback.print_exc()
            _leave(1)
        if hasattr(module, "live"):
            steps.append(module.live)
    generators = iter(steps)
    current = [None]

    def step():
        try:
            while True:
                if current[0] is None:
                    live = next(generators, None)
                    if live is None:
                        bpy.app.timers.register(_run, first_interval=0.1)
                        return None
                    current[0] = live()
                try:
                    return max(0.01, float(next(current[0])))
                except StopIteration:
                    current[0] = None
        except BaseException:  # live() keeps its own failures for the tests; anything else ends the run
            traceback.print_exc()
            _leave(1)

    bpy.app.timers.register(step, first_interval=0.1)
    return None


def _watch():
    import gui_util
    gui_util.watch_blender()  # (its draws counted from the first)


_watch()
bpy.app.timers.register(_start, first_interval=0.0)

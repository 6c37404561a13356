"""Helpers for the GUI tests (gui_test_*.py, run by run_gui.py; test code, not shipped): the 3D view
of the window, and the panels' draw wrapped to record what it draws."""

import subprocess
import traceback

import bpy
import numpy as np


def view3d():
    """The first 3D view of the GUI: (window, area, its main region)."""
    for window in bpy.context.window_manager.windows:
        for area in window.screen.areas:
            if area.type == 'VIEW_3D':
                region = next(r for r in area.regions if r.type == 'WINDOW')
                return window, area, region
    raise AssertionError("no 3D view in the GUI")


def sidebar():
    """The 3D view's sidebar region."""
    _, area, _ = view3d()
    return next(r for r in area.regions if r.type == 'UI')


def xdotool(*args):
    """Real input through the X server: xdotool run in the background (Blender's event loop goes on,
    as it must to see the input), waited for until it is sent."""
    process = subprocess.Popen(["xdotool", *args])
    while process.poll() is None:
        yield 0.05
    assert process.returncode == 0, f"xdotool {' '.join(args)} failed"


def open_sidebar():
    """A live() step (`bar = yield from open_sidebar()`): the splash dismissed (twice: 4.3 opens it again,
    late), the 3D view's sidebar shown on the Space-Time tab; the sidebar."""
    yield from xdotool("key", "Escape")  # the splash
    yield 1.0
    yield from xdotool("key", "Escape")  # 4.3 opens it again, late
    yield 1.0
    _, area, _ = view3d()
    area.spaces[0].show_region_ui = True
    yield 0.5
    bar = sidebar()
    bar.active_panel_category = "Space-Time"
    return bar


class LayoutRecorder:
    """A UILayout passed through to the real one (and the layouts it makes, likewise): each call that
    _skip() refuses is not made (None), each other one made and then passed to _record() to note what
    was drawn into the list `seen`. The subclasses say what to skip and what to note."""

    def __init__(self, layout, seen):
        object.__setattr__(self, "_layout", layout)
        object.__setattr__(self, "_seen", seen)

    def _skip(self, name, args):
        return False

    def _record(self, name, args, kw):
        pass

    def __getattr__(self, name):
        attr = getattr(self._layout, name)
        if not callable(attr):
            return attr

        def call(*args, **kw):
            if self._skip(name, args):
                return None
            out = attr(*args, **kw)
            self._record(name, args, kw)
            return type(self)(out, self._seen) if isinstance(out, bpy.types.UILayout) else out
        return call

    def __setattr__(self, name, value):
        setattr(self._layout, name, value)


def recorded_draw(name, draw, calls, errors, seen, recorder):
    """The panel `name`'s draw wrapped: each call counted in calls[name], drawn through recorder (a
    LayoutRecorder class) into seen[name] (emptied first), any exception kept in errors and raised."""

    class Self:
        def __init__(self, panel):
            self.layout = recorder(panel.layout, seen[name])

    def wrapped(panel, context):
        calls[name] += 1
        seen[name].clear()
        try:
            draw(Self(panel), context)
        except Exception:
            errors.append(f"{name}: {traceback.format_exc()}")
            raise
    return wrapped


def add_stroke_to(drawing, points):
    """A new stroke at the end of a Grease Pencil drawing through `points` (world space)."""
    drawing.add_strokes([len(points)])
    data = drawing.attributes["position"].data
    flat = np.empty(3 * len(data), np.float32)
    data.foreach_get("vector", flat)
    flat[len(flat) - 3 * len(points):] = np.asarray(points, np.float32).ravel()
    data.foreach_set("vector", flat)

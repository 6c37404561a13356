"""Helpers for the GUI tests (gui_test_*.py, run by run_gui.py; test code, not shipped): the 3D view
of the window, and the panels' draw wrapped to record what it draws."""

import os
import subprocess
import traceback

import bpy
import numpy as np

import blender_util as U

SHOTS = {}  # the screenshots taken, by name: their paths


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


def guarded(state, steps):
    """A live() generator running `steps` (a generator), keeping a failure's traceback in
    state["error"] for the tests (a live() step must not raise into Blender's timers)."""
    try:
        yield from steps
    except Exception:
        state["error"] = traceback.format_exc()
        print(state["error"])


def dismiss_splash():
    """A live() step: the splash dismissed (twice: 4.3 opens it again, late)."""
    yield from xdotool("key", "Escape")
    yield 1.0
    yield from xdotool("key", "Escape")
    yield 1.0


def open_sidebar():
    """A live() step (`bar = yield from open_sidebar()`): the splash dismissed (twice: 4.3 opens it again,
    late), the 3D view's sidebar shown on the Space-Time tab; the sidebar."""
    yield from dismiss_splash()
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


def in_view():
    """The context of the panel's buttons: the 3D view (its main region, as a button's
    INVOKE_REGION_WIN call has it)."""
    window, area, region = view3d()
    return bpy.context.temp_override(window=window, area=area, region=region)


def press(name, **props):
    """A button of the panel: the operator invoked in the 3D view, pushing its undo step as a button
    does. Returns its result."""
    with in_view():
        return getattr(bpy.ops.spacetime_sketch, name)('INVOKE_DEFAULT', True, **props)


def shots_dir():
    return os.path.join(U.tmp_dir(), "screenshots")


def screenshot(name):
    """The whole X screen as Blender drew it (ImageMagick's import), kept in the test's tmp dir and read
    back: pixels H x W x 3 (uint8), row 0 at the top. Blender's window fills the screen."""
    os.makedirs(shots_dir(), exist_ok=True)
    path = os.path.join(shots_dir(), f"{name.replace(' ', '-')}.png")
    subprocess.run(["import", "-window", "root", path], check=True, timeout=60, capture_output=True)
    image = bpy.data.images.load(path, check_existing=False)
    try:
        w, h = image.size
        flat = np.empty(w * h * image.channels, np.float32)
        image.pixels.foreach_get(flat)
        pixels = flat.reshape(h, w, image.channels)[::-1, :, :3]
    finally:
        bpy.data.images.remove(image)
    pixels = np.round(pixels * 255).astype(np.uint8)
    window = bpy.context.window_manager.windows[0]
    assert (window.x, window.y, window.width, window.height) == (0, 0, w, h), "the window does not fill the screen"
    SHOTS[name] = path
    return pixels


def region_box(region, screen_height):
    """(top, bottom, left, right) of a region in the screenshot (X's rows from the top)."""
    window = bpy.context.window_manager.windows[0]
    left = window.x + region.x
    bottom = screen_height - (window.y + region.y)
    return bottom - region.height, bottom, left, left + region.width


def crop(pixels, region):
    top, bottom, left, right = region_box(region, pixels.shape[0])
    return pixels[top:bottom, left:right]


def park():
    """The pointer over the 3D view's middle: no hover highlight or tooltip in the sidebar."""
    window, _, region = view3d()
    height = window.height
    x, y = to_screen(region, region.width // 3, region.height // 2, height)
    yield from xdotool("mousemove", str(x), str(y))


def to_screen(region, x, y_from_top, screen_height):
    top, _, left, _ = region_box(region, screen_height)
    return int(left + x), int(top + y_from_top)


def click(x, y, *button):
    """A real click at screen point (x, y): the pointer moved there first, and given time to be seen
    there (hover) before the button goes down; button: xdotool's click arguments (default: "1")."""
    yield from xdotool("mousemove", str(x), str(y))
    yield 0.3
    yield from xdotool("click", *(button or ("1",)))


def pen(points):
    """A real stroke: button down, moves with the pen's pauses, up."""
    yield from xdotool("mousemove", str(points[0][0] + 4), str(points[0][1] + 4))
    yield 0.4
    args = ["mousemove", str(points[0][0]), str(points[0][1]), "mousedown", "1"]
    for x, y in points[1:]:
        args += ["sleep", "0.02", "mousemove", str(x), str(y)]
    args += ["sleep", "0.05", "mouseup", "1"]
    yield from xdotool(*args)
    yield 1.0


def pen_paced(points, steps, pause_at=None, pause=0.0, during=None):
    """A real stroke with a pen's pace: steps[i] seconds between points i and i + 1 (its speed along
    the stroke), and, at point pause_at, the button held still for `pause` seconds (a pen's pause),
    during() called meanwhile (what Blender has done mid-stroke). Returns what during() returned."""
    def moves(first, last):
        args = []
        for i in range(first, last):
            args += ["sleep", f"{steps[i]:.3f}", "mousemove", str(points[i + 1][0]), str(points[i + 1][1])]
        return args
    k = len(points) - 1 if pause_at is None else pause_at
    yield from xdotool("mousemove", str(points[0][0] + 4), str(points[0][1] + 4))
    yield 0.4
    yield from xdotool("mousemove", str(points[0][0]), str(points[0][1]), "mousedown", "1", *moves(0, k))
    seen = None
    if pause_at is not None:
        yield pause / 2
        seen = during() if during is not None else None
        yield pause / 2
    yield from xdotool(*moves(k, len(points) - 1), "sleep", "0.05", "mouseup", "1")
    yield 1.0
    return seen


def attribute(drawing, name):
    """A drawing's point attribute in bulk (float or boolean values), a copy."""
    attr = drawing.attributes[name]
    values = np.empty(len(attr.data), bool if attr.data_type == 'BOOLEAN' else np.float32)
    attr.data.foreach_get("value", values)
    return values


def checks(state):
    """A GUI test's checks (state["checks"]) once its live() ran; the test fails with live()'s own
    traceback when live() failed (gui_util.guarded kept it in state["error"])."""
    import pytest
    if state["error"]:
        pytest.fail("live() failed:\n" + state["error"])
    return state["checks"]


def on_screen(points_ws, region, screen_height):
    """World points as the 3D view's main region shows them: screen points (x, y from the top) for
    xdotool, None for a point the view cannot show (behind it)."""
    from bpy_extras import view3d_utils
    out = []
    for p in points_ws:
        xy = view3d_utils.location_3d_to_region_2d(region, region.data, tuple(p))
        out.append(to_screen(region, xy[0], region.height - xy[1], screen_height) if xy is not None else None)
    return out


def sub_panel_header(bar, settle, name):
    """A live() step: where sub-panel `name`'s header is drawn in the sidebar `bar`. The sidebar
    drawn without it (its poll patched to say no) differs from its header down. Returns (top,
    bottom) of its label's line, from the region's top. settle: a live() step that lets the sidebar
    draw (what the caller changed drawn first: a mode left, the active motion)."""
    cls = getattr(bpy.types, name)
    yield from settle()
    shown = crop(screenshot(f"{name}-to-locate"), bar)
    cls.poll = classmethod(lambda cls, context: False)
    try:
        yield from settle()
        hidden = crop(screenshot(f"{name}-hidden"), bar)
    finally:
        del cls.poll  # the sub-panels' own again
    rows = np.flatnonzero((shown[:, :-40] != hidden[:, :-40]).any(axis=(1, 2)))  # (tabs, scroll bar left out)
    assert len(rows), f"the header of {name} is not drawn"
    # Its label's line: the first run of changed rows (the headers below it moved up).
    breaks = np.flatnonzero(np.diff(rows) > 1)
    line = rows[:breaks[0] + 1] if len(breaks) else rows
    assert line[-1] - line[0] < 30 and line[-1] < bar.height - 4, (name, line)
    return int(line[0]), int(line[-1])

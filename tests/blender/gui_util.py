"""Helpers for the GUI tests (gui_test_*.py, run by run_gui.py; test code, not shipped): the 3D view
of the window, and the panels' draw wrapped to record what it draws."""

import os
import subprocess
import time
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


# --- Waiting for Blender's state -----------------------------------------------------------------
# A GUI test never waits a fixed time for Blender: each step waits until Blender's state shows what
# it waits for (the 3D view drawn again, a stroke stored, an undo step applied, Live's re-bake done),
# its timeout only a bound after which the test fails, naming what did not happen.

TIMEOUT = 60.0  # seconds: a failure bound (a loaded machine can be slow), never a delay
_DRAWS = [0]    # how many times the 3D views' main regions were drawn
_UNDOS = [0]    # how many undo or redo steps Blender applied


def _count_draw():
    _DRAWS[0] += 1


def _count_undo(*_args):
    _UNDOS[0] += 1


def watch_blender():
    """Counts the 3D views' draws and the undo and redo steps applied (run_gui.py calls it as Blender
    starts; once)."""
    if getattr(watch_blender, "done", False):
        return
    watch_blender.done = True
    bpy.types.SpaceView3D.draw_handler_add(_count_draw, (), 'WINDOW', 'POST_PIXEL')
    for handlers in (bpy.app.handlers.undo_post, bpy.app.handlers.redo_post):
        handlers.append(_count_undo)


def until(condition, what, timeout=None, must=True):
    """A live() step (`value = yield from until(...)`): yields to the event loop until condition()
    returns something true, and returns it; an AssertionError naming `what` when it has not after
    `timeout` seconds (default TIMEOUT), or, with must=False, its last value (for a test to check)."""
    limit = TIMEOUT if timeout is None else timeout
    start = time.monotonic()
    while True:
        value = condition()
        if value:
            return value
        if time.monotonic() - start > limit:
            if not must:
                return value
            raise AssertionError(f"{what}: not within {limit:g} s (Blender {bpy.app.version_string})")
        yield 0.02


def redrawn(times=2):
    """A live() step: the window drawn again `times` times (every area tagged for a redraw each
    time), so that Blender has handled the input sent before (the event loop went round after it)
    and the screen shows the data as it now is (a second draw: the first one's frame is on the
    screen)."""
    watch_blender()
    for _ in range(times):
        seen = _DRAWS[0]
        for window in bpy.context.window_manager.windows:
            for area in window.screen.areas:
                area.tag_redraw()
        yield from until(lambda: _DRAWS[0] > seen, "the 3D view drawn again")


def steady(region, what="the sidebar"):
    """A live() step: the window redrawn until two screenshots in a row show `region` alike (what
    moves there, a panel sliding into place, has come to rest)."""
    last, start = None, time.monotonic()
    while True:
        yield from redrawn(1)
        now = crop(screenshot("steady"), region)
        if last is not None and np.array_equal(now, last):
            return
        if time.monotonic() - start > TIMEOUT:
            raise AssertionError(f"{what} still changing after {TIMEOUT:g} s")
        last = now


def live_idle():
    """Whether Live has nothing left to do: no catch-up pending (watch.py's timer, changed strokes
    noted) or running, and no operator of the add-on running modal (a bake in steps)."""
    watch = U.addon("watch")
    wm = bpy.context.window_manager
    return (not bpy.app.timers.is_registered(watch._tick) and not watch._dirty
            and not any(op.bl_idname.startswith("SPACETIME_SKETCH_OT_") for w in wm.windows for op in w.modal_operators))


def settled():
    """A live() step: what was sent handled (two redraws), then Live idle (live_idle)."""
    yield from redrawn()
    yield from until(live_idle, "Live's re-bake done")


def modal_running(prefix=""):
    """Whether an operator whose bl_idname starts with `prefix` (any: "") runs modal in a window."""
    wm = bpy.context.window_manager
    return any(op.bl_idname.startswith(prefix) for w in wm.windows for op in w.modal_operators)


def key(*keys, done=None, what=None, must=True):
    """A live() step: real key presses (xdotool key KEYS), waited for until done() (a condition on
    Blender's state: what the keys do), when given, holds (must=False: or not, for a test to check);
    then until Blender handled them (redrawn). (Live's re-bake after them: settled().)"""
    yield from xdotool("key", *keys)
    if done is not None:
        yield from until(done, what or f"what {' '.join(keys)} does", must=must)
    yield from redrawn()


def undo(keys="ctrl+z"):
    """A live() step: Ctrl+Z (or the keys given: ctrl+shift+z redoes) pressed for real, waited for
    until Blender applied the undo (redo) step and Live caught up after it."""
    watch_blender()
    seen = _UNDOS[0]
    yield from key(keys, done=lambda: _UNDOS[0] > seen, what=f"the undo step of {keys}")
    yield from until(live_idle, f"Live's catch-up after {keys}")


def modal_done(prefix=""):
    """A live() step: waited for until no operator whose bl_idname starts with `prefix` runs modal
    (a drag, a box selection ended by the button's release), then Live's re-bake after it."""
    yield from redrawn()
    yield from until(lambda: not modal_running(prefix), f"the modal operator {prefix or ''} done")
    yield from until(live_idle, "Live's re-bake done")


def ready():
    """A live() step: Blender's window up, filling the screen, and drawn (run_gui.py turned the
    splash off: nothing covers the window)."""
    watch_blender()

    def up():
        wm = bpy.context.window_manager
        if wm is None or not len(wm.windows):
            return False
        window = wm.windows[0]
        size = subprocess.run(["xdotool", "getdisplaygeometry"], capture_output=True, text=True).stdout.split()
        return [str(window.width), str(window.height)] == size and any(a.type == 'VIEW_3D' for a in window.screen.areas)
    yield from until(up, "Blender's window up, filling the screen")
    yield from redrawn()


def dismiss_splash():
    """The former name of ready() (the splash is off: run_gui.py)."""
    yield from ready()


def open_sidebar():
    """A live() step (`bar = yield from open_sidebar()`): Blender ready, the 3D view's sidebar shown
    on the Space-Time tab, drawn; the sidebar. (Blender refuses the tab, "read-only", until the
    sidebar has drawn its tabs.)"""
    yield from ready()
    _, area, _ = view3d()
    area.spaces[0].show_region_ui = True

    def on_the_tab():
        bar = sidebar()
        if bar.width <= 1:
            return False
        try:
            bar.active_panel_category = "Space-Time"
        except AttributeError:  # (its tabs not drawn yet)
            area.tag_redraw()
            return False
        return bar.active_panel_category == "Space-Time"
    yield from until(on_the_tab, "the sidebar shown on the Space-Time tab")
    yield from redrawn()
    return sidebar()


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
    """A real click at screen point (x, y): the pointer moved there first, and seen there by Blender
    (hover: redrawn) before the button goes down; button: xdotool's click arguments (default: "1").
    Then Blender has handled the click (redrawn); the caller waits for what it does."""
    yield from xdotool("mousemove", str(x), str(y))
    yield from redrawn()
    yield from xdotool("click", *(button or ("1",)))
    yield from redrawn()


def _modal_names():
    wm = bpy.context.window_manager
    return [op.bl_idname for w in wm.windows for op in w.modal_operators]


def drag(points, what="the drag"):
    """A real drag through screen points (x, y): the pointer brought to the first one (seen there by
    Blender: a gizmo under it highlighted), the button pressed (the press handled) and moved to the
    second one, waited for until Blender runs the drag's modal operator (a box selection, a gizmo's tweak: one more in a
    window's modal operators); then each further move handled before the next one (redrawn), the
    button released, and waited for until that operator is done (and Live's re-bake after it).
    Returns the operator's bl_idname."""
    at = lambda p: [str(int(round(p[0]))), str(int(round(p[1])))]  # noqa: E731
    yield from xdotool("mousemove", *at(points[0]))
    yield from redrawn()
    before = _modal_names()
    yield from xdotool("mousedown", "1")
    yield from redrawn()  # (the press handled before the pointer moves: else Blender sees no drag)
    yield from xdotool("mousemove", *at(points[1]))

    def started():
        now = _modal_names()
        for name in before:
            if name in now:
                now.remove(name)
        return now[0] if now else None
    name = yield from until(started, f"{what} started (a modal operator running)")
    for p in points[2:]:
        yield from xdotool("mousemove", *at(p))
        yield from redrawn(1)
    yield from xdotool("mouseup", "1")
    yield from redrawn()
    yield from until(lambda: _modal_names().count(name) <= before.count(name), f"{what} ({name}) done")
    yield from until(live_idle, "Live's re-bake done")
    return name


def stroke_total(obj):
    """How many strokes a Grease Pencil object holds (every layer, every keyframe)."""
    return sum(len(f.drawing.strokes) for layer in obj.data.layers for f in layer.frames if f.drawing is not None)


def _drawn_on():
    """The object the pen draws on (the active one, in draw mode) and its strokes now."""
    obj = bpy.context.active_object
    name = obj.name if obj is not None and obj.type == 'GREASEPENCIL' else None
    return name, (stroke_total(obj) if name else 0)


def _stroke_stored(name, before, done):
    """A live() step after the pen's button went up: waited for until Blender stored the stroke (the
    object drawn on holds one more; or done(), when given: what the stroke does instead, e.g. an
    eraser's), then for Live's re-bake."""
    if done is None:
        assert name is not None, "the pen draws on no Grease Pencil object"
        done = lambda: name in bpy.data.objects and stroke_total(bpy.data.objects[name]) > before  # noqa: E731
    yield from until(done, "the pen's stroke stored")
    yield from settled()


def pen(points, done=None):
    """A real stroke: the pointer brought over its start (seen there by Blender), button down,
    moves, up; then waited for until Blender stored it and Live re-baked (_stroke_stored)."""
    name, before = _drawn_on()
    yield from xdotool("mousemove", str(points[0][0] + 4), str(points[0][1] + 4))
    yield from redrawn()
    args = ["mousemove", str(points[0][0]), str(points[0][1]), "mousedown", "1"]
    for x, y in points[1:]:
        args += ["sleep", "0.02", "mousemove", str(x), str(y)]
    args += ["sleep", "0.05", "mouseup", "1"]
    yield from xdotool(*args)
    yield from _stroke_stored(name, before, done)


def pen_paced(points, steps, pause_at=None, pause=0.0, during=None):
    """A real stroke with a pen's pace: steps[i] seconds between points i and i + 1 (its speed along
    the stroke), and, at point pause_at, the button held still for `pause` seconds (a pen's pause),
    during() called meanwhile (what Blender has done mid-stroke), once Blender handled the moves
    before it. Returns what during() returned. Then waited for as pen() is. (The pace is what the pen
    does; what Blender recorded of it is in the stroke's delta_time: tests read that.)"""
    def moves(first, last):
        args = []
        for i in range(first, last):
            args += ["sleep", f"{steps[i]:.3f}", "mousemove", str(points[i + 1][0]), str(points[i + 1][1])]
        return args
    name, before = _drawn_on()
    k = len(points) - 1 if pause_at is None else pause_at
    yield from xdotool("mousemove", str(points[0][0] + 4), str(points[0][1] + 4))
    yield from redrawn()
    started = time.monotonic()
    yield from xdotool("mousemove", str(points[0][0]), str(points[0][1]), "mousedown", "1", *moves(0, k))
    seen = None
    if pause_at is not None:
        yield from redrawn()  # (the moves so far handled: the stroke is under way)
        seen = during() if during is not None else None
        left = pause - (time.monotonic() - started - sum(steps[:k]))
        if left > 0:  # (the pen's own pause: held still that long in all, whatever Blender took)
            yield left
    yield from xdotool(*moves(k, len(points) - 1), "sleep", "0.05", "mouseup", "1")
    yield from _stroke_stored(name, before, None)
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


# --- What Blender recorded of a pen's pace ----------------------------------------------------------
# Blender keeps a stroke's times as it took the pen's events (on a loaded machine in bursts; 5.2
# drops a held-still pen's samples as the stroke ends): tests derive what they expect from those
# stored times, never from the pace the test meant to draw at.

PAUSE_SECONDS = 0.25  # a pause lasts that long at least...
PAUSE_SHARE = 0.15    # ... and that share of the stroke's time...
PAUSE_SLOWER = 3.0    # ... over segments each that many times slower than the rest of the stroke...
PAUSE_STANDS_OUT = 1.5  # ... and that many times as long as any gap between samples elsewhere


def arc_positions(points):
    """Arc length from a polyline's start at each of its points (N)."""
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])


def along(points, polyline, back=0.02):
    """Where each of a sequence of points moving along a polyline lies along it: its nearest point's
    arc length from the start, among the places no further back than `back` (a share of the length)
    from the previous point's (a stroke that runs back over itself, as a pen's first hook does, is
    not taken for its earlier part)."""
    polyline = np.asarray(polyline, float)
    s = arc_positions(polyline)
    a, b = polyline[:-1], polyline[1:]
    d = b - a
    length2 = np.maximum((d * d).sum(axis=1), 1e-18)
    out, previous = [], 0.0
    for p in np.asarray(points, float):
        u = np.clip(((p - a) * d).sum(axis=1) / length2, 0.0, 1.0)
        gap = np.linalg.norm(a + u[:, None] * d - p, axis=1)
        at = s[:-1] + u * np.diff(s)
        gap[at < previous - back * s[-1]] = np.inf
        k = int(np.argmin(gap))
        previous = float(at[k])
        out.append(previous)
    return np.array(out)


def recorded_pauses(points, times):
    """The pauses Blender recorded in a stroke (points N x D, times its delta_time): [(first, last)]
    point indices, each a run of consecutive segments every one of them PAUSE_SLOWER times slower
    than the rest of the stroke (time per arc length; a still segment is slower than any), lasting
    PAUSE_SECONDS and PAUSE_SHARE of the stroke's time in all, and PAUSE_STANDS_OUT times as long as
    any gap between samples outside such runs. A pen held still shows as several samples in one
    place (4.3) or as one long slow segment (5.2 drops the still samples); a burst's gap (Blender
    busy, the events then taken together) is as long as the others of the stroke."""
    s, t = arc_positions(points), np.asarray(times, float)
    ds, dt = np.diff(s), np.diff(t)
    if t[-1] <= 0.0 or s[-1] <= 0.0:
        return []
    rest = (t[-1] - dt) / np.maximum(s[-1] - ds, 1e-12)  # (the pace of the stroke but that segment)
    slow = dt > PAUSE_SLOWER * rest * ds
    runs, k = [], 0
    while k < len(slow):
        if not slow[k]:
            k += 1
            continue
        end = k
        while end < len(slow) and slow[end]:
            end += 1
        if t[end] - t[k] >= max(PAUSE_SECONDS, PAUSE_SHARE * t[-1]):
            runs.append((k, end))
        k = end
    # (each standing out from the gaps at which Blender took the pen's events elsewhere: 1.5 times the
    # longest; a loaded machine's lag before a burst can last 0.7 s)
    inside = np.zeros(len(dt), bool)
    for a, b in runs:
        inside[a:b] = True
    elsewhere = float(dt[~inside].max()) if (~inside).any() else 0.0
    return [(a, b) for a, b in runs if t[b] - t[a] >= PAUSE_STANDS_OUT * elsewhere]


def pace_followed(points, times, bodies):
    """How a motion along a recorded stroke follows the stroke's recorded times: bodies (F x J x D,
    the joints at each frame, root first, in the stroke's coordinates). For each recorded pause, the
    frames the root spends on it and the frames expected there: its recorded time at the rate the
    motion takes the stroke's recorded time (frames per recorded second over the root's travel). Also
    the frames the root spends on the stroke after the last pause, and their recorded time (the core
    keeps a pause's time and the time of the run after it; it re-times the pen's first gap and smooths
    jitter within runs). A dict (for the tests' messages too)."""
    points, times = np.asarray(points, float), np.asarray(times, float)
    s = arc_positions(points)
    root = along(np.asarray(bodies, float)[:, 0], points)
    recorded_at = lambda x: float(np.interp(x, s, times))  # noqa: E731  (when the pen was there)
    frames = len(root)
    covered = recorded_at(root[-1]) - recorded_at(root[0])  # (the recorded time the root's travel spans)
    rate = (frames - 1) / covered if covered > 0 else float("nan")
    pauses = recorded_pauses(points, times)
    margin = 0.01 * s[-1]
    out = {"root along": np.round(root, 2).tolist(), "stroke length": float(s[-1]), "pauses": [],
           "frames per recorded second": rate}
    for a, b in pauses:
        on = int(((root >= s[a] - margin) & (root <= s[b] + margin)).sum())
        out["pauses"].append({"points": (a, b), "along": (float(s[a]), float(s[b])), "seconds": float(times[b] - times[a]),
                              "frames": on, "expected": rate * float(times[b] - times[a]),
                              "share of length": float((s[b] - s[a]) / s[-1])})
    if pauses:
        b = pauses[-1][1]
        out["after the last pause"] = {"frames": int((root > s[b] + margin).sum()),
                                       "seconds": recorded_at(root[-1]) - float(times[b])}
    return out

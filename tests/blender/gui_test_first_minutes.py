"""In Blender's GUI: what a newcomer sees in the first minutes (issue 11, points 2, 4, 5, 7). From
the default scene (its camera looking at the origin at an angle), a stroke drawn for real (xdotool's
pen, in both Blenders: 4.3, which Debian ships without brush assets, given its Pen brush first as
the add-on does) in front view: the panel shows which stroke will be baked, that the bake sets
Inherit Scale: None, and warns that the camera sees it foreshortened (a red box around Look Through
Camera); Bake warns in the status bar in a few words (its width on screen is the short warning
line's), the whole warning in the Info editor. Look Through Camera: the 3D view is the camera view
and Grease Pencil draws facing it; a stroke drawn for real there is not warned about until the
camera zooms in (the panel: it leaves the camera's frame), bakes without a warning, and the status
bar shows the short success line (its width on screen is the short line's, not the full one's,
which is in the Info editor). The Settings sub-panel groups its settings under Line, Timing, Bones
and Keys; More Settings, opened by a real click on its header, holds the rare ones. Every label the
panel and those sub-panels draw fits the sidebar.

live() runs first, with Blender's event loop; screenshots are kept in the test's tmp dir under
screenshots/ and read back; the tests check what it saw."""

import collections
import os
import traceback

import blf
import bpy
import numpy as np

import blender_util as U
import gui_util as G
from gui_util import click, crop, in_view, park, press, screenshot, to_screen, view3d

ops = U.addon("ops")

PANEL = "SPACETIME_SKETCH_PT_bake"
SETTINGS, MORE = "SPACETIME_SKETCH_PT_settings", "SPACETIME_SKETCH_PT_more_settings"
LIVE = {"error": None, "checks": {}}


# --- Recording what the panel draws ------------------------------------------------------------------

class _Recorder(G.LayoutRecorder):
    """A UILayout passed through to the real one, recording the labels drawn: (kind, text, split),
    kind "label", "prop" (a property's label, drawn in the split's label column when split; a row's
    or column's heading likewise), "check" (a checkbox's label: beside it, in the split's field
    column when split), "button" or "placeholder"."""

    drop = set()  # operators not drawn (to find a button on screen: what changes without it)

    def _skip(self, name, args):
        return name == "operator" and args and args[0] in _Recorder.drop

    def _record(self, name, args, kw):
        split = self._layout.use_property_split
        if kw.get("placeholder"):
            self._seen.append(("placeholder", kw["placeholder"], split))
        if kw.get("heading"):
            self._seen.append(("prop", kw["heading"], split))
        if name == "label":
            self._seen.append(("label", kw.get("text", args[0] if args else ""), False))
        elif name in ("prop", "prop_search") and len(args) >= 2:
            text = kw.get("text")
            rna = args[0].bl_rna.properties[args[1]]
            if text is None:
                text = rna.name
            check = name == "prop" and rna.type == 'BOOLEAN' and not kw.get("icon") and not kw.get("toggle")
            if text:
                self._seen.append(("check" if check else "prop", text, split))
        elif name == "operator":
            self._seen.append(("button", kw.get("text") or _op_label(args[0]), False))


def _op_label(idname):
    module, name = idname.split(".")
    return getattr(getattr(bpy.ops, module), name).get_rna_type().name


class _Drawn:
    """Every Space-Time panel's draw wrapped: calls counted, exceptions kept, labels recorded."""

    def __init__(self):
        self.calls, self.errors, self.seen, self.saved = collections.Counter(), [], collections.defaultdict(list), []

    def install(self):
        for name in dir(bpy.types):
            if name.startswith("SPACETIME_SKETCH_PT_"):
                cls = getattr(bpy.types, name)
                self.saved.append((cls, cls.draw))
                cls.draw = self._wrap(name, cls.draw)

    def uninstall(self):
        for cls, draw in self.saved:
            cls.draw = draw
        self.saved.clear()

    def reset(self):
        self.calls.clear()
        self.seen.clear()

    def _wrap(self, name, draw):
        return G.recorded_draw(name, draw, self.calls, self.errors, self.seen, _Recorder)


# --- Reading the screen ----------------------------------------------------------------------------

def red_pixels(pixels):
    """Pixels of the theme's alert red (an alert box's buttons)."""
    p = pixels.astype(np.int32)
    return int(((p[..., 0] > p[..., 1] + 50) & (p[..., 0] > p[..., 2] + 50)).sum())


def status_bar(pixels):
    """The status bar: the window's rows below every area of its screen (a global area Python does
    not list)."""
    window = bpy.context.window_manager.windows[0]
    height = min(area.y for area in window.screen.areas)
    assert 10 < height < 80, height
    # Its top rows left out: in 4.3 they show the edge of the area above (the timeline's scroll bar,
    # which changes when the pointer moves over the window).
    return pixels[pixels.shape[0] - height + 4:]


def changed_columns(a, b):
    """The first run of changed columns (gaps under 40 px): the report, which comes first from the
    left (4.3 also redraws the icons at the status bar's right end)."""
    cols = np.flatnonzero((a != b).any(axis=(0, 2)))
    if not len(cols):
        return None
    gaps = np.flatnonzero(np.diff(cols) >= 40)
    return int(cols[0]), int(cols[gaps[0]] if len(gaps) else cols[-1])


def text_width(text):
    """The width in pixels of a line in the interface's font (the widget style, at the UI scale)."""
    style = bpy.context.preferences.ui_styles[0].widget
    blf.size(0, style.points * bpy.context.preferences.system.ui_scale)
    return blf.dimensions(0, text)[0]


# --- The scene, and a pen ----------------------------------------------------------------------------

def build():
    """The default scene without its cube: its camera, a three-bone Rig at the origin, a new Grease
    Pencil object to draw on; the panel's draft filled (From b0 To b2)."""
    with in_view():
        if bpy.context.mode != 'OBJECT':
            bpy.ops.object.mode_set(mode='OBJECT')
        cube = bpy.data.objects.get("Cube")
        if cube is not None:
            bpy.data.objects.remove(cube)
        scene = bpy.context.scene
        assert scene.camera is not None and scene.camera.name == "Camera"  # the default one, at an angle
        # (a motion lasts as long as its drawing: the scene leaves room for it whatever pace Blender
        # recorded of the pen; a loaded machine records a slower one, 70 frames for the 40 drawn)
        scene.frame_start, scene.frame_end = 1, 250
        scene.frame_set(1)
        rig = U.add_chain("Rig", [(-0.9, 0, 0.5), (-0.3, 0, 0.5), (0.3, 0, 0.5), (0.9, 0, 0.5)])
        bpy.ops.object.select_all(action='DESELECT')
        bpy.ops.object.grease_pencil_add(type='EMPTY', location=(0, 0, 0))
        gp = bpy.context.active_object
        gp.name = "Stroke"
        s = scene.spacetime_sketch
        s.stroke, s.armature, s.from_bone, s.to_bone = gp, rig, "b0", "b2"
        bpy.ops.ed.undo_push(message="scene built")
    return gp


def draw_stroke(points):
    """A real stroke: in Grease Pencil draw mode, xdotool's button down, moves, up (screen pixels).
    Draw mode's brush set up first as the add-on does (compat.ensure_draw_brush: Debian's 4.3 ships
    no brush assets, and its draw tool has no brush then). The pen must draw it: no stroke added
    otherwise (live() stops, naming it)."""
    with in_view():
        if bpy.context.mode != 'PAINT_GREASE_PENCIL':
            bpy.ops.object.mode_set(mode='PAINT_GREASE_PENCIL')
        made = U.addon("compat").ensure_draw_brush(bpy.context)
        bpy.ops.wm.tool_set_by_id(name="builtin.brush")  # the Draw tool (4.3 may start with another)
    brush = bpy.context.scene.tool_settings.gpencil_paint.brush
    LIVE["checks"].setdefault("brushes", []).append((brush.name if brush is not None else None, made))
    yield from G.redrawn()
    gp = bpy.context.active_object
    before = _stroke_count(gp)
    yield from G.pen(points)  # (the pointer into the view first: the tool's cursor takes it up)
    after = _stroke_count(gp)
    LIVE["checks"].setdefault("pen", []).append((before, after))
    if after != before + 1:
        raise AssertionError(f"the pen drew {after - before} strokes in Blender {bpy.app.version_string} "
                             f"(1 expected; brush {LIVE['checks']['brushes'][-1]})")
    with in_view():
        bpy.ops.object.mode_set(mode='OBJECT')
    yield from G.redrawn()


def _stroke_count(gp):
    layer = gp.data.layers.active
    frame = next((f for f in layer.frames if f.frame_number == 1), None)
    return 0 if frame is None or frame.drawing is None else len(frame.drawing.strokes)


def arc_on_screen(region, height, box=None, n=30):
    """An arc in the middle of a box of the 3D view (left, right, bottom, top in region pixels from
    the bottom left; default: the middle of the view), in screen pixels (from the top left)."""
    window = bpy.context.window_manager.windows[0]
    left, right, bottom, top = box or (0.3 * region.width, 0.6 * region.width, 0.35 * region.height,
                                       0.6 * region.height)
    cx, cy = window.x + region.x + 0.5 * (left + right), height - (window.y + region.y + 0.5 * (bottom + top))
    half_w, half_h = 0.3 * (right - left), 0.25 * (top - bottom)
    x = np.linspace(-1.0, 1.0, n)
    return [(int(cx + half_w * a), int(cy + half_h - 2 * half_h * (1 - a * a))) for a in x]


def camera_frame_box(region, space):
    """The camera's frame in the 3D view looking through it (region pixels from the bottom left)."""
    from bpy_extras.view3d_utils import location_3d_to_region_2d
    cam = bpy.context.scene.camera
    corners = [cam.matrix_world @ c for c in cam.data.view_frame(scene=bpy.context.scene)]
    xy = np.array([tuple(location_3d_to_region_2d(region, space.region_3d, c)) for c in corners])
    return xy[:, 0].min(), xy[:, 0].max(), xy[:, 1].min(), xy[:, 1].max()


def click_bake(drawn, bar, settle, baked):
    """A real click on the panel's Bake button, found on screen: the rows that change when the
    panel is drawn without it. Waits until baked() says it baked; located and clicked again once if
    it did not within 20 s (the click seen, but not on the button)."""
    for attempt in range(2):
        yield from settle()
        shown = crop(screenshot("bake-button-to-locate"), bar)
        _Recorder.drop.add("spacetime_sketch.bake")
        try:
            yield from settle()
            hidden = crop(screenshot("bake-button-hidden"), bar)
        finally:
            _Recorder.drop.clear()
        rows = np.flatnonzero((shown[:, :-40] != hidden[:, :-40]).any(axis=(1, 2)))
        assert len(rows), "the Bake button is not drawn"
        yield from settle()
        height = bpy.context.window_manager.windows[0].height
        x, y = to_screen(bar, bar.width * 0.25, rows[0] + 10, height)
        yield from click(x, y)
        yield from G.until(baked, "the bake", timeout=20.0, must=False)
        yield from G.settled()
        yield from park()
        if baked():
            return
        LIVE["checks"].setdefault("bake clicks retried", 0)
        LIVE["checks"]["bake clicks retried"] += 1


def info_editor_reports():
    """What the Info editor lists (every report of the window manager's): the Properties editor
    turned into an Info editor for a moment, its reports selected and copied (Ctrl+C there), read
    back from the clipboard."""
    window = bpy.context.window_manager.windows[0]
    area = next(a for a in window.screen.areas if a.type == 'PROPERTIES')
    area.type = 'INFO'
    try:
        region = next(r for r in area.regions if r.type == 'WINDOW')
        with bpy.context.temp_override(window=window, area=area, region=region):
            bpy.context.window_manager.clipboard = ""
            assert bpy.ops.info.select_all(action='SELECT') == {'FINISHED'}
            assert bpy.ops.info.report_copy() == {'FINISHED'}
        return bpy.context.window_manager.clipboard.splitlines()
    finally:
        area.type = 'PROPERTIES'


def open_more_settings(drawn, bar, settle):
    """More Settings (closed at first) opened by a real click on its header. To bring its header into
    the sidebar's height, Layers and Settings above it are drawn empty meanwhile (their headers stay;
    screenshots then show Settings, and More Settings open). Returns how many times More Settings
    was drawn just before and just after the click."""
    blanked = [getattr(bpy.types, name) for name in ("SPACETIME_SKETCH_PT_layers", SETTINGS)]
    saved = [cls.draw for cls in blanked]
    try:
        blanked[0].draw = lambda self, context: None
        yield from settle()
        screenshot("8-settings")  # (Settings under the Layers header)
        blanked[1].draw = lambda self, context: None
        top, bottom = yield from G.sub_panel_header(bar, settle, MORE)
        yield from settle()
        closed = drawn.calls[MORE]
        height = bpy.context.window_manager.windows[0].height
        x, y = to_screen(bar, bar.width // 2, (top + bottom) // 2, height)
        yield from click(x, y)
        yield from park()
        yield from settle()
        screenshot("8-more-settings-open")
        opened = drawn.calls[MORE]
    finally:
        for cls, draw in zip(blanked, saved):
            cls.draw = draw
    yield from settle()
    return closed, opened


def last_stroke_points(gp):
    layer = gp.data.layers.active
    drawing = next(f for f in layer.frames if f.frame_number == 1).drawing
    offsets = [o.value for o in drawing.curve_offsets]
    return len(offsets) - 1, offsets[-1] - offsets[-2]


# --- live() ------------------------------------------------------------------------------------------

def live():
    drawn = _Drawn()
    shots = os.path.join(U.tmp_dir(), "screenshots")
    if os.path.isdir(shots):
        for name in os.listdir(shots):
            os.remove(os.path.join(shots, name))
    os.makedirs(shots, exist_ok=True)
    system = bpy.context.preferences.system
    overlap = system.use_region_overlap
    system.use_region_overlap = False  # the sidebar opaque: its pixels are the panel's alone
    reports = []
    original = ops.Baked.report

    def report(self, op):  # what the bake said: kept for the tests, then said
        reports.append({"short": self.summary.short_line(), "full": self.summary.line(), "status": self.status(),
                        "warnings": list(self.summary.warnings)})
        return original(self, op)
    ops.Baked.report = report
    try:
        yield from _live(drawn, reports)
    except Exception:
        LIVE["error"] = traceback.format_exc()
        print(LIVE["error"])
    finally:
        ops.Baked.report = original
        drawn.uninstall()
        system.use_region_overlap = overlap


def _live(drawn, reports):
    checks = LIVE["checks"]
    bar = yield from G.open_sidebar()
    window, area, region = view3d()
    space = area.spaces.active
    height = window.height
    checks["sidebar width"] = bar.width
    drawn.install()

    def settle():
        for _ in range(2):
            drawn.reset()
            area.tag_redraw()
            yield from G.until(lambda: drawn.calls[PANEL], "the sidebar drawn again")
        yield from G.steady(bar)  # (its panels come to rest)

    gp = build()
    # 1. Front view, drawing on the front plane (as a newcomer would), a stroke drawn for real.
    ts = bpy.context.scene.tool_settings
    ts.gpencil_sculpt.lock_axis, ts.gpencil_stroke_placement_view3d = 'AXIS_Y', 'ORIGIN'
    with in_view():
        bpy.ops.view3d.view_axis(type='FRONT')
    yield from G.redrawn()
    yield from draw_stroke(arc_on_screen(region, height))
    yield from park()
    yield from settle()
    shot = screenshot("1-drawn-in-front-view")
    strokes, points = last_stroke_points(gp)
    checks["layer"] = gp.data.layers.active.name
    checks["front"] = {"strokes": strokes, "points": points, "seen": list(drawn.seen[PANEL]),
                       "red": red_pixels(crop(shot, bar)), "errors": list(drawn.errors)}
    before_bake = status_bar(shot)
    before_any_bake = before_bake
    # 2. Bake (the panel's button): it bakes, and warns in the status bar.
    motions = bpy.data.objects["Rig"].spacetime_sketch.motions
    yield from click_bake(drawn, bar, settle, lambda: len(motions) > 0)
    checks["bake 1"] = len(motions)
    shot = screenshot("2-baked-with-a-warning")
    checks["bake 1 report"] = dict(reports[-1]) if reports else None
    checks["bake 1 status"] = changed_columns(before_bake, status_bar(shot))
    checks["bake 1 status pixels"] = status_bar(shot)
    checks["status width"] = status_bar(shot).shape[1]
    checks["info 1"] = info_editor_reports()
    yield from settle()
    shot = screenshot("3-the-motion")
    checks["motion"] = {"seen": list(drawn.seen[PANEL]), "red": red_pixels(crop(shot, bar)),
                        "motions": [m.name for m in bpy.data.objects["Rig"].spacetime_sketch.motions],
                        "errors": list(drawn.errors)}
    # The motion's Camera field is empty: it shows the scene's camera's name (renamed: it changes).
    camera = bpy.context.scene.camera
    camera.name = "WWWWWWWW"
    yield from settle()
    renamed = crop(screenshot("3-the-scene-camera-renamed"), bar)
    camera.name = "Camera"
    checks["camera name shown"] = int(((renamed != crop(shot, bar)).any(axis=2)).sum())
    yield from settle()
    shot = screenshot("3-the-motion-again")
    # 3. Look Through Camera (the panel's button).
    view_before = crop(shot, region)
    checks["before look"] = {"perspective": space.region_3d.view_perspective, "lock": ts.gpencil_sculpt.lock_axis}
    checks["look"] = str(press("look_through_camera"))
    yield from settle()
    shot = screenshot("4-looking-through-the-camera")
    checks["after look"] = {"perspective": space.region_3d.view_perspective, "lock": ts.gpencil_sculpt.lock_axis,
                            "placement": ts.gpencil_stroke_placement_view3d,
                            "local camera": space.use_local_camera,
                            "view changed": float((crop(shot, region) != view_before).any(axis=2).mean())}
    # 4. A stroke drawn for real looking through the camera; Bake: no warning, the short line.
    yield from draw_stroke(arc_on_screen(region, height, camera_frame_box(region, space)))
    yield from park()
    yield from settle()
    shot = screenshot("5-drawn-in-camera-view")
    strokes, points = last_stroke_points(gp)
    checks["camera"] = {"strokes": strokes, "points": points, "seen": list(drawn.seen[PANEL]),
                        "red": red_pixels(crop(shot, bar)), "errors": list(drawn.errors)}
    # The camera zoomed in (four times the focal length): the stroke leaves its frame, the panel says so.
    lens = bpy.context.scene.camera.data.lens
    bpy.context.scene.camera.data.lens = 4.0 * lens
    try:
        yield from settle()
        shot = screenshot("5-zoomed-in-the-stroke-leaves-the-frame")
        checks["out of frame"] = {"seen": list(drawn.seen[PANEL]), "red": red_pixels(crop(shot, bar)),
                                  "errors": list(drawn.errors)}
    finally:
        bpy.context.scene.camera.data.lens = lens
    yield from settle()

    def faded():  # the first bake's report gone from the status bar (as it was before any bake, but its right end)
        now = status_bar(screenshot("6-before-the-second-bake"))
        width = now.shape[1] * 3 // 4
        return now.shape == before_any_bake.shape and np.array_equal(now[:, :width], before_any_bake[:, :width])
    yield from G.until(faded, "the first bake's report faded from the status bar", timeout=30.0, must=False)
    shot = screenshot("6-before-the-second-bake")
    before_bake = status_bar(shot)
    keys = len(reports)
    yield from click_bake(drawn, bar, settle, lambda: len(reports) > keys)
    checks["bake 2"] = len(reports) - keys
    shot = screenshot("7-baked")
    checks["bake 2 report"] = dict(reports[-1]) if len(reports) > 1 else None
    checks["bake 2 status"] = changed_columns(before_bake, status_bar(shot))
    checks["info 2"] = info_editor_reports()
    # 5. The Settings sub-panel (open) and More Settings, opened by its header.
    yield from settle()
    settings_drawn = drawn.calls[SETTINGS]
    closed, opened = yield from open_more_settings(drawn, bar, settle)
    checks["settings"] = {"seen": list(drawn.seen[SETTINGS]), "more": list(drawn.seen[MORE]),
                          "calls": (settings_drawn, closed, opened, drawn.calls[MORE]), "errors": list(drawn.errors)}


# --- The tests: what live() saw ----------------------------------------------------------------------

def live_checks():
    return G.checks(LIVE)


def labels(seen, kind=None):
    return [text for k, text, _ in seen if kind is None or k == kind]


def test_a_stroke_drawn_in_front_view_shows_the_stroke_and_the_warning_in_the_panel():
    front = live_checks()["front"]
    assert not front["errors"], front["errors"]
    assert front["strokes"] == 1 and front["points"] > 10, front  # a real stroke, drawn
    shown = labels(front["seen"], "label")
    assert f"{live_checks()['layer']}, frame 1: {front['points']} points" in shown, shown
    assert "Camera sees it foreshortened" in shown, shown
    assert "Look Through Camera" in labels(front["seen"], "button")
    assert front["red"] > 500, front["red"]  # the alert box's button, on screen
    # Before the bake: the line's child bones (b1, b2) will be set to Inherit Scale: None.
    assert "Sets Inherit Scale: None on 2 bones" in shown, shown


def test_the_strokes_are_drawn_by_the_pen():
    """Both strokes drawn for real, by xdotool's pen (each added one stroke), in 4.3 too: its Pen
    brush made as the add-on makes it (Debian's 4.3 ships no brush assets); 5.2 keeps its own."""
    checks = live_checks()
    assert checks["pen"] == [(0, 1), (1, 2)], checks["pen"]
    (first, second) = checks["brushes"]
    assert first[0] is not None and second == (first[0], False), checks["brushes"]  # (made once at most)
    if bpy.app.version < (5, 0, 0):
        assert first == ("Pen", True), checks["brushes"]


def test_bake_warns_in_the_status_bar():
    checks = live_checks()
    assert checks["bake 1"] == 1  # the click made the motion
    report = checks["bake 1 report"]
    assert report and any("foreshortened" in w for w in report["warnings"]), report
    assert checks["bake 1 status"] is not None, "the status bar did not change after Bake"
    # The warning's banner: the theme's warning orange in the status bar.
    p = checks["bake 1 status pixels"].astype(np.int32)
    orange = ((p[..., 0] > 150) & (p[..., 1] > 60) & (p[..., 0] > p[..., 1] + 30) & (p[..., 2] < p[..., 1] - 30)).sum()
    assert orange > 50, orange


def test_the_status_bars_warning_is_short_and_fits():
    checks = live_checks()
    report = checks["bake 1 report"]
    status = report["status"]
    # In the interface's words, what was baked and the warning in a few words (the rest: see Info).
    assert status.startswith("Baked 'b0-b2': ") and " keys. Warning: the stroke is foreshortened from the camera (" \
        in status and status.endswith("see Info)"), status
    assert len(status) <= 100 and "degrees" not in status, status
    (warning,) = [w for w in report["warnings"] if "foreshortened" in w]
    assert warning not in status and f"warning: {warning}" in report["full"]
    # On screen: the width of what changed in the status bar is the short warning line's (and its
    # icon's), not the whole warning's; and it ends inside the status bar.
    span = checks["bake 1 status"]
    drawn = span[1] - span[0]
    short, whole = text_width(status), text_width(warning)
    assert whole > 1.5 * short, (short, whole)
    assert 0.8 * short < drawn < short + 80, (drawn, short, whole, status)
    assert span[1] < checks["status width"]


def test_the_info_editor_has_the_full_lines():
    """The full line of each bake (the body ratio, the whole warning) is in the Info editor, with
    the short line the status bar showed."""
    checks = live_checks()
    for info, report in ((checks["info 1"], checks["bake 1 report"]), (checks["info 2"], checks["bake 2 report"])):
        assert report["full"] in info, (report["full"], info)
        assert report["status"] in info, (report["status"], info)
        assert "body ratio b=" in report["full"] and "body ratio" not in report["status"]
    (warning,) = [w for w in checks["bake 1 report"]["warnings"] if "foreshortened" in w]
    assert any(f"warning: {warning}" in line for line in checks["info 1"]), checks["info 1"]


def test_the_panel_shows_the_motions_base_stroke():
    motion = live_checks()["motion"]
    assert not motion["errors"] and motion["motions"] == ["b0-b2"], motion
    shown = labels(motion["seen"], "label")
    points = live_checks()["front"]["points"]
    assert f"{live_checks()['layer']}, frame 1: {points} points" in shown, shown
    assert "Camera sees it foreshortened" in shown and motion["red"] > 500
    # Baked: the bones are Inherit Scale: None already, the note is gone.
    assert not any("Inherit Scale" in text for text in shown), shown


def test_an_empty_camera_field_shows_the_scenes_camera():
    assert live_checks()["camera name shown"] > 100


def test_look_through_camera_makes_the_view_the_camera_view_and_draws_facing_it():
    checks = live_checks()
    assert checks["before look"] == {"perspective": 'ORTHO', "lock": 'AXIS_Y'}, checks["before look"]
    assert checks["look"] == "{'FINISHED'}"
    after = checks["after look"]
    assert after["perspective"] == 'CAMERA' and after["lock"] == 'VIEW' and after["placement"] == 'ORIGIN', after
    assert not after["local camera"]  # the scene's camera: the view's own not needed
    assert after["view changed"] > 0.2, after  # the camera's frame, on screen


def test_a_stroke_drawn_through_the_camera_is_not_warned_about():
    cam = live_checks()["camera"]
    assert not cam["errors"] and cam["strokes"] == 2 and cam["points"] > 10, cam
    shown = labels(cam["seen"], "label")
    assert f"{live_checks()['layer']}, frame 1: {cam['points']} points" in shown, shown  # the base: the last stroke now
    assert not any("camera sees" in t or "leaves the camera" in t for t in shown), shown
    assert cam["red"] < 50, cam["red"]
    report = live_checks()["bake 2 report"]
    assert report and report["warnings"] == [], report


def test_a_stroke_that_leaves_the_cameras_frame_is_warned_about_in_the_panel():
    """The stroke drawn through the camera, the camera zoomed in: the panel's red box says it leaves
    the camera's frame (and not that it is foreshortened)."""
    out = live_checks()["out of frame"]
    assert not out["errors"], out["errors"]
    shown = labels(out["seen"], "label")
    assert "Leaves the camera's frame" in shown, shown
    assert "Camera sees it foreshortened" not in shown, shown
    assert out["red"] > 500, out["red"]  # the alert box, on screen
    assert live_checks()["camera"]["red"] < 50  # (not before the zoom)


def test_the_short_success_line_is_in_the_status_bar():
    checks = live_checks()
    assert checks["bake 2"] == 1  # the click baked
    report = checks["bake 2 report"]
    assert report["short"].startswith("Baked 'b0-b2'"), report
    span = checks["bake 2 status"]
    assert span is not None, "the status bar did not change after Bake"
    drawn = span[1] - span[0]
    short, full = text_width(report["short"]), text_width(report["full"])
    assert full > 1.3 * short, (short, full)
    # The short line (and its icon), not the full one; and it fits the status bar.
    assert 0.8 * short < drawn < short + 80, (drawn, short, full, report)
    assert span[1] < checks["status width"]
    assert report["status"] == report["short"]  # (no warning: the short line itself)


def grouped(seen):
    """What a panel drew as [(heading label, [the labels of the properties under it])]."""
    out = []
    for kind, text, _ in seen:
        if kind == "label":
            out.append((text, []))
        elif kind in ("prop", "check"):
            assert out, f"{text!r} comes before any heading"
            out[-1][1].append(text)
    return out


def test_the_settings_are_grouped_and_the_rare_ones_are_in_more_settings():
    settings = live_checks()["settings"]
    # Settings drawn (open at first), More Settings not until its header was clicked, then drawn.
    drawn_settings, more_closed, more_opened, more_after = settings["calls"]
    assert drawn_settings > 0 and more_closed == 0 and more_opened > 0 and more_after > 0, settings["calls"]
    assert not settings["errors"], settings["errors"]
    groups = grouped(settings["seen"])
    assert [heading for heading, _ in groups] == ["Line", "Timing", "Bones", "Keys"], groups
    groups = dict(groups)
    assert groups["Line"] == ["Behavior", "Joints"], groups
    assert groups["Timing"] == ["Timing", "Stretch", "Range", "Start", "Speed"], groups  # (as long as drawn)
    assert groups["Bones"] == ["Bones", "Inherit Stretch"], groups
    assert groups["Keys"][0] == "Keys", groups
    # More Settings: the settings rarely changed.
    more = labels(settings["more"])
    assert more == ["Clamp Stretch", "Key Span", "Loop", "Allow Bones"], more
    assert not set(more) & set(labels(settings["seen"]))


def test_every_label_of_the_panel_fits_the_sidebar():
    checks = live_checks()
    width = checks["sidebar width"]
    scale = bpy.context.preferences.system.ui_scale
    # The panel's room: the sidebar less its tabs, margins and a box's, and an icon (measured on the
    # screenshots: in a box of a 292-pixel sidebar a label is cut after 190 pixels). A split property's
    # label: 40% of it; its field (an ID's, with its icon and eyedropper): the rest.
    inner = width - 65 * scale
    room = {"label": inner - 25 * scale, "button": inner - 25 * scale, "prop": 0.4 * inner - 10 * scale,
            "placeholder": 0.6 * inner - 50 * scale, "check": 0.6 * inner - 30 * scale}
    assert text_width("Camera (scene's)") > room["prop"], (text_width("Camera (scene's)"), room)  # (was cut)
    cut = text_width("The camera sees the stroke foreshortened")
    assert cut > room["label"], (cut, room, width)  # (cut on the screenshot)
    drawn = {state: checks[state]["seen"] for state in ("front", "motion", "camera", "out of frame")}
    # The sub-panels: Settings and More Settings (their columns as wide as the panel's: on the
    # screenshot of More Settings open, its split labels end where the panel's do).
    drawn["Settings"], drawn["More Settings"] = checks["settings"]["seen"], checks["settings"]["more"]
    assert len(drawn["Settings"]) > 10 and len(drawn["More Settings"]) >= 4, drawn
    for state, seen in drawn.items():
        for kind, text, split in seen:
            limit = room[kind] if split or kind in ("label", "button", "placeholder") else room["label"]
            assert text_width(text) <= limit, (state, kind, text, text_width(text), limit)

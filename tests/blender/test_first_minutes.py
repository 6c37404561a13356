"""What a newcomer hits in the first ten minutes (issue 11), headless: a motion lasts as long as it was
drawn (point 3)."""

import json
import os

import bpy
import numpy as np
import pytest

import blender_util as U

operations = U.addon("operations")
BakeError = U.addon("errors").BakeError


def scene_with(name="arc_bursty", fps=24, frames=(1, 250), current=1):
    scene = U.new_scene()
    scene.frame_start, scene.frame_end = frames
    scene.render.fps, scene.render.fps_base = fps, 1.0
    scene.frame_current = current
    U.add_camera(orthographic=True)
    points, delta_time = U.recorded_stroke(name)
    U.add_stroke("Stroke", points, delta_time)
    U.add_chain("Rig", [(0, 0, 0), (0, 0.3, 0), (0, 0.6, 0), (0, 0.9, 0)])
    return scene, points, delta_time


def duration(points, delta_time):
    import spacetime_sketch_native as native
    return native.clean_timing(points, delta_time)[4]


def bake(**kw):
    return operations.bake_new(bpy.context, "Stroke", "Rig", "b0", "b2", replace_existing=True, **kw)


def test_a_pen_stroke_lasts_as_long_as_it_was_drawn():
    scene, points, delta_time = scene_with()
    seconds = duration(points, delta_time)
    assert 1.0 < seconds < 3.0  # the recording took about two seconds
    summary = bake()
    assert summary.frames == (1, 1 + round(seconds * 24))
    assert f"the drawing's {seconds:.2g} s at 24 fps" in summary.line()
    # The keys span exactly those frames.
    keys = U.all_keys(bpy.data.objects["Rig"])[('pose.bones["b1"].rotation_quaternion', 0)]
    assert keys[0, 0] == 1 and keys[-1, 0] == summary.frames[1] and len(keys) == summary.frames[1]
    # Twice as fast: half the frames; at 48 fps: twice as many; from a start of its own.
    assert bake(speed=2.0).frames == (1, 1 + round(seconds * 12))
    scene.render.fps = 48
    assert bake(start=30).frames == (30, 30 + round(seconds * 48))
    assert "the drawing's" in bake(start=30).line()


def test_the_scene_range_or_a_range_of_ones_own_remain_options():
    scene, points, delta_time = scene_with()
    summary = bake(range_mode="scene")
    assert summary.frames == (1, 250) and "(the scene's range)" in summary.line()
    summary = bake(frames=(10, 70))
    assert summary.frames == (10, 70) and "(its own range)" in summary.line()


def test_without_pen_timing_or_with_key_lines_the_scene_range_applies():
    scene, points, _ = scene_with()
    U.add_stroke("Plain", points)  # no delta_time: a stroke drawn from a script
    summary = operations.bake_new(bpy.context, "Plain", "Rig", "b0", "b2", motion="plain")
    assert summary.frames == (1, 250)
    # As long as its drawing, explicitly: refused with the reason.
    with pytest.raises(BakeError, match="lasts as long as its drawing, but its base stroke has no pen timing"):
        operations.bake_new(bpy.context, "Plain", "Rig", "b0", "b2", motion="drawn", range_mode="drawing")


def test_a_drawing_longer_than_the_scene_says_how_to_fit_it():
    scene, points, delta_time = scene_with(frames=(1, 30))
    seconds = duration(points, delta_time)
    with pytest.raises(BakeError, match=r"lasts as long as its drawing, .* s: frames 1-\d+ go outside the scene's "
                                        r"frames 1-30: widen the scene's frame range, raise the motion's speed") as info:
        bake()
    assert "\n" not in str(info.value)
    assert bpy.data.objects["Rig"].animation_data is None
    assert bake(speed=round(seconds * 24 / 29 + 0.5, 1)).frames[1] <= 30


def test_the_panel_starts_a_new_motion_at_the_current_frame():
    scene, points, delta_time = scene_with(current=40)
    s = scene.spacetime_sketch
    s.stroke, s.armature, s.from_bone, s.to_bone = bpy.data.objects["Stroke"], bpy.data.objects["Rig"], "b0", "b2"
    assert bpy.ops.spacetime_sketch.bake() == {'FINISHED'}
    (m,) = bpy.data.objects["Rig"].spacetime_sketch.motions
    assert (m.range_mode, m.start_frame) == ("auto", 40)
    keys = U.all_keys(bpy.data.objects["Rig"])[('pose.bones["b1"].rotation_quaternion', 0)]
    assert keys[0, 0] == 40 and keys[-1, 0] == 40 + round(duration(points, delta_time) * 24)


def test_the_command_line_starts_at_the_range_start_and_takes_speed(tmp_path):
    scene, points, delta_time = scene_with(frames=(5, 250), current=100)
    path = os.path.join(U.tmp_dir(), f"speed-{os.getpid()}.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    report = os.path.join(U.tmp_dir(), f"speed-{os.getpid()}.json")
    r = U.run_command(path, "bake", "--stroke", "Stroke", "--armature", "Rig", "--chain", "b0:b2", "--speed", "0.5",
                      "--report", report)
    assert r.returncode == 0, r.stderr
    data = json.load(open(report))
    seconds = duration(points, delta_time)
    assert data["frames"] == [5, 5 + round(seconds * 48)] and data["frames_from"].startswith("the drawing's")
    r = U.run_command(path, "set", "--armature", "Rig", "--motion", "b0-b2", "--range", "scene")
    assert r.returncode == 0 and "over frames 5-250 (the scene's range)" in r.stdout, r.stderr


# --- Point 2: a stroke drawn from another view is caught -------------------------------------------

def default_camera(name="Camera"):
    """Blender's default scene camera: at (7.36, -6.93, 4.96), looking at the origin at an angle."""
    cam = U.add_camera(name=name, orthographic=False, location=(7.3589, -6.9258, 4.9583),
                       rotation=(np.radians(63.6), 0.0, np.radians(46.7)))
    return cam


def front_view_stroke(n=40):
    """A stroke drawn in Blender's front view: on the plane y = 0 (the default drawing plane then)."""
    x = np.linspace(-1.5, 1.5, n)
    return np.column_stack([x, np.zeros(n), 1.0 + 0.4 * np.sin(2.0 * x)])


def camera_view_stroke(cam, n=40, depth=8.0, width=1.2):
    """The same shape drawn looking through the camera: on a plane facing it, `depth` in front."""
    m = np.array(cam.matrix_world.normalized())
    right, up, back = m[:3, 0], m[:3, 1], m[:3, 2]
    x = np.linspace(-1.0, 1.0, n)
    centre = m[:3, 3] - depth * back
    return centre + width * (x[:, None] * right + 0.3 * np.sin(2.0 * x)[:, None] * up)


def newcomer_scene():
    scene = U.new_scene()
    scene.frame_start, scene.frame_end = 1, 40
    cam = default_camera()
    U.add_chain("Rig", [(0, 0, 0.5), (0, 0.2, 0.5), (0, 0.4, 0.5), (0, 0.6, 0.5)])
    return scene, cam


def test_a_stroke_drawn_in_front_view_and_baked_through_the_default_camera_is_warned_about():
    scene, cam = newcomer_scene()
    U.add_stroke("Stroke", front_view_stroke())
    summary = bake(range_mode="scene")
    assert len(summary.frames) == 2 and summary.keys > 0  # it still bakes
    (warning,) = [w for w in summary.warnings if "foreshortened" in w]
    angle = float(warning.split("turned ")[1].split(" degrees")[0])
    assert 40 < angle < 60, warning  # the default camera looks at the front view's plane ~50 degrees off
    assert "Look Through Camera" in warning and "camera 'Camera'" in warning
    assert f"warning: {warning}" in summary.line()
    assert summary.report()["warnings"] == summary.warnings


def test_a_stroke_drawn_looking_through_the_camera_is_not_warned_about():
    scene, cam = newcomer_scene()
    U.add_stroke("Stroke", camera_view_stroke(cam))
    summary = bake(range_mode="scene")
    assert summary.warnings == [] and "warning" not in summary.line()


def test_a_stroke_that_leaves_the_cameras_frame_is_warned_about():
    scene, cam = newcomer_scene()
    points = camera_view_stroke(cam, width=6.0)  # much wider than the view at that depth
    U.add_stroke("Stroke", points)
    summary = bake(range_mode="scene")
    (warning,) = [w for w in summary.warnings if "outside" in w]
    assert "of the 40 points of the stroke of 'Stroke' lie outside camera 'Camera''s frame at frame 1" in warning
    assert not any("foreshortened" in w for w in summary.warnings)


def test_the_warning_is_in_the_command_lines_line_and_report(tmp_path):
    scene, cam = newcomer_scene()
    U.add_stroke("Stroke", front_view_stroke())
    path = os.path.join(U.tmp_dir(), f"view-{os.getpid()}.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    report = os.path.join(U.tmp_dir(), f"view-{os.getpid()}.json")
    r = U.run_command(path, "bake", "--stroke", "Stroke", "--armature", "Rig", "--chain", "b0:b2", "--report", report)
    assert r.returncode == 0, r.stderr
    (line,) = [x for x in r.stdout.splitlines() if x.startswith("spacetime_sketch:")]
    assert "warning: the stroke of 'Stroke' is drawn on a plane turned" in line
    assert any("foreshortened" in w for w in json.load(open(report))["warnings"])


# --- Point 4: messages in the interface's words ----------------------------------------------------

def test_the_short_line_fits_the_status_bar_and_speaks_the_interfaces_words():
    scene, cam = newcomer_scene()
    U.add_stroke("Stroke", camera_view_stroke(cam))
    summary = bake(range_mode="scene")
    short = summary.short_line()
    assert short.startswith("Baked 'b0-b2': 3 bones, frames 1-40, ") and "keys" in short
    assert "set Inherit Scale: None on 2 bones" in short
    assert len(short) < 100 and "inherit_scale" not in short and "b=" not in short
    assert len(summary.line()) > len(short)  # the full line stays for the Info editor and the command line


class _Operator:
    """What an operator's report() was given: [(kind, text)], in order."""

    def __init__(self):
        self.said = []

    def report(self, kind, text):
        self.said.append((kind, text))


def said_by(baked):
    op = _Operator()
    baked.report(op)
    return op.said


def test_a_bakes_warning_is_short_in_the_status_bar_and_whole_in_the_info_editor():
    ops = U.addon("ops")
    scene, cam = newcomer_scene()
    U.add_stroke("Stroke", front_view_stroke())
    summary = bake(range_mode="scene")
    (warning,) = [w for w in summary.warnings if "foreshortened" in w]
    assert len(warning) > 150  # (the whole warning: far too long for the status bar)
    (info, status) = said_by(ops.Baked(summary))
    # The Info editor: the full line, the whole warning in it.
    assert info == ({'INFO'}, summary.line()) and f"warning: {warning}" in info[1]
    # The status bar: a warning, what was baked and the warning in a few words, in the interface's words.
    assert status[0] == {'WARNING'}
    assert status[1].startswith(f"Baked 'b0-b2': {summary.keys:,} keys. Warning: the stroke is foreshortened from "
                                "the camera ("), status
    assert status[1].endswith("see Info)") and len(status[1]) <= 100, (len(status[1]), status)
    assert "degrees" not in status[1] and "camera 'Camera'" not in status[1]
    # The full warnings stay plain text for --report.
    assert json.loads(json.dumps(summary.report()["warnings"])) == [str(w) for w in summary.warnings]


def test_the_status_bars_warning_for_a_stroke_that_leaves_the_frame_and_for_two_warnings():
    ops = U.addon("ops")
    scene, cam = newcomer_scene()
    U.add_stroke("Stroke", camera_view_stroke(cam, width=6.0))
    summary = bake(range_mode="scene")
    (warning,) = summary.warnings
    (info, status) = said_by(ops.Baked(summary))
    assert f"warning: {warning}" in info[1] and "lie outside camera 'Camera''s frame at frame 1" in info[1]
    assert status == ({'WARNING'}, f"Baked 'b0-b2': {summary.keys:,} keys. Warning: the stroke leaves the camera's "
                                   "frame (see Info)")
    # Drawn in front view, much wider: both, the first named, the other counted.
    U.add_stroke("Wide", front_view_stroke() * np.array([4.0, 1.0, 1.0]))
    summary = operations.bake_new(bpy.context, "Wide", "Rig", "b0", "b2", replace_existing=True, range_mode="scene")
    assert len(summary.warnings) == 2, summary.warnings
    (info, status) = said_by(ops.Baked(summary, "muted layer 'Over-sketch'"))
    assert info[1].startswith("muted layer 'Over-sketch'; baked motion 'b0-b2'")
    assert all(f"warning: {w}" in info[1] for w in summary.warnings)
    assert status == ({'WARNING'}, "Muted layer 'Over-sketch'. Warning: the stroke is foreshortened from the camera "
                                   "(+1 more, see Info)"), status
    assert len(status[1]) <= 100
    # No warning: the short success line, an INFO.
    U.add_stroke("Framed", camera_view_stroke(cam))
    summary = operations.bake_new(bpy.context, "Framed", "Rig", "b0", "b2", replace_existing=True, range_mode="scene")
    assert said_by(ops.Baked(summary)) == [({'INFO'}, summary.line()), ({'INFO'}, summary.short_line())]


def test_the_panel_asks_only_for_what_is_missing():
    scene, cam = newcomer_scene()
    U.add_stroke("Stroke", camera_view_stroke(cam))
    bpy.context.view_layer.objects.active = None
    s = scene.spacetime_sketch
    s.stroke, s.armature, s.from_bone, s.to_bone = bpy.data.objects["Stroke"], None, "b0", "b2"
    with pytest.raises(RuntimeError, match="choose an armature first$") as info:
        bpy.ops.spacetime_sketch.bake()
    assert "stroke" not in str(info.value)
    s.stroke, s.armature = None, bpy.data.objects["Rig"]
    with pytest.raises(RuntimeError, match=r"choose a stroke \(Grease Pencil object\) first$"):
        bpy.ops.spacetime_sketch.bake()
    s.stroke, s.armature, s.to_bone = None, None, ""
    with pytest.raises(RuntimeError, match=r"choose a stroke \(Grease Pencil object\), an armature and the body line's "
                                           r"From and To bones first \(From Selected Bones fills them in pose mode\)"):
        bpy.ops.spacetime_sketch.bake()


# --- Point 2: Look Through Camera (headless: the drawing plane; the view itself: gui_test_first_minutes) --

def test_look_through_camera_makes_grease_pencil_draw_facing_the_view():
    scene, cam = newcomer_scene()
    ts = scene.tool_settings
    ts.gpencil_sculpt.lock_axis, ts.gpencil_stroke_placement_view3d = 'AXIS_Y', 'SURFACE'  # the front plane
    assert bpy.ops.spacetime_sketch.look_through_camera() == {'FINISHED'}
    assert ts.gpencil_sculpt.lock_axis == 'VIEW' and ts.gpencil_stroke_placement_view3d == 'ORIGIN'
    # Placed at the 3D cursor: kept (that plane faces the view too).
    ts.gpencil_stroke_placement_view3d = 'CURSOR'
    assert bpy.ops.spacetime_sketch.look_through_camera() == {'FINISHED'}
    assert ts.gpencil_stroke_placement_view3d == 'CURSOR'
    # Without a camera: said so, nothing changed.
    scene.camera = None
    ts.gpencil_sculpt.lock_axis = 'AXIS_Y'
    with pytest.raises(RuntimeError, match="has no camera: add one"):
        bpy.ops.spacetime_sketch.look_through_camera()
    assert ts.gpencil_sculpt.lock_axis == 'AXIS_Y'


def test_look_through_camera_takes_the_motions_camera():
    scene, cam = newcomer_scene()
    other = U.add_camera(name="Side", location=(20, 0, 1))
    scene.camera = cam
    U.add_stroke("Stroke", camera_view_stroke(cam))
    operations.create_motion(bpy.context, "Stroke", "Rig", "b0", "b2", camera="Side")
    ops = U.addon("ops")
    assert ops.bake_camera(bpy.context) == other  # the motion's, not the scene's
    rig = bpy.data.objects["Rig"]
    m = rig.spacetime_sketch.motions[0]
    m.camera, m.camera_name = None, ""  # (as the file keeps a motion without a camera of its own)
    assert ops.bake_camera(bpy.context) == cam


# --- Point 5: the panel tells what it will use ------------------------------------------------------

def test_the_panel_previews_the_stroke_a_draft_and_a_motion_bake():
    preview = U.addon("preview")
    scene, cam = newcomer_scene()
    gp = U.add_stroke("Stroke", front_view_stroke(n=37))
    shown = preview.draft_stroke(scene, gp)
    assert (shown.layer, shown.frames, shown.points, shown.key_lines) == ("Lines", [1], 37, False)
    assert shown.text() == "Lines, frame 1: 37 points"
    # Seen through the default camera: foreshortened, as the bake will say.
    (warning,) = preview.warnings(scene, cam, shown, "the stroke")
    assert preview.short_warning(warning) == "Camera sees it foreshortened"
    # Drawn looking through the camera but wider than its frame: the panel says it leaves the frame.
    wide = U.add_stroke("Wide", camera_view_stroke(cam, width=6.0))
    (warning,) = preview.warnings(scene, cam, preview.draft_stroke(scene, wide), "the stroke")
    assert preview.short_warning(warning) == "Leaves the camera's frame"
    # The motion's base: the same stroke (the last one of its keyframe), now 40 points drawn in camera view.
    bake(range_mode="scene")
    item = bpy.data.objects["Rig"].spacetime_sketch.motions[0]
    assert preview.base_stroke(item).text() == "Lines, frame 1: 37 points"
    drawing = gp.data.layers["Lines"].frames[0].drawing
    drawing.add_strokes([40])
    position = drawing.attributes["position"].data
    flat = np.empty(3 * len(position), np.float32)
    position.foreach_get("vector", flat)
    flat[-120:] = camera_view_stroke(cam).astype(np.float32).ravel()
    position.foreach_set("vector", flat)
    shown = preview.base_stroke(item)
    assert shown.text() == "Lines, frame 1: 40 points" and preview.warnings(scene, cam, shown, "the stroke") == []
    # Key lines: how many, and their points.
    U.add_key_lines("Keys", [front_view_stroke(n=10), front_view_stroke(n=12)], [1, 20])
    shown = preview.draft_stroke(scene, bpy.data.objects["Keys"])
    assert shown.key_lines and shown.frames == [1, 20] and shown.text() == "Keys: 2 key lines, 22 points"
    # Nothing drawn yet.
    empty = bpy.data.objects.new("Empty GP", U.gp_collection().new("Empty GP"))
    scene.collection.objects.link(empty)
    assert preview.draft_stroke(scene, empty) is None


def test_the_panel_says_which_bones_the_bake_sets_to_inherit_scale_none():
    preview = U.addon("preview")
    scene, cam = newcomer_scene()
    rig = bpy.data.objects["Rig"]
    assert preview.inherit_scale_none(rig, "b0", "b2", False) == ["b1", "b2"]  # the children, not the root
    assert preview.inherit_scale_none(rig, "b0", "b2", True) == []  # Inherit Stretch on: kept
    assert preview.inherit_scale_none(rig, "b2", "b2", False) == []  # one bone: no child
    assert preview.inherit_scale_none(rig, "b0", "nope", False) == []  # not set up yet
    U.add_stroke("Stroke", camera_view_stroke(cam))
    summary = bake(range_mode="scene")
    assert "set Inherit Scale: None on 2 bones" in summary.short_line()  # what the note announced
    assert preview.inherit_scale_none(rig, "b0", "b2", False) == []  # done: nothing left to change

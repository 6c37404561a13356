"""Issue 20, points 3 and 4, headless in both Blenders: with Live on, nothing the add-on says asks for
a Bake (every operator run, every panel drawn, their reports and labels collected), and the first
bake of a Quick Start motion plays as drawn (the scene's playback range set to the motion's; later
bakes leave it alone; the panel shows both). Undoing the range with the bake is checked in the GUI
(gui_test_overlay_undo.py)."""

import re

import bpy
import numpy as np
import pytest

import blender_util as U
import sketch_util as S

quick, ui = U.addon("quick"), U.addon("ui")
# What asks the user for a Bake (the buttons' own names, "Bake", "Bake All", "Copy and Bake", are not
# requests: only reports and labels are read).
ASKS_FOR_BAKE = re.compile(r"\b(press|then|and|take a|needs? a)\s+(re-?)?bake\b|\bbake (it |them )?again\b", re.I)
# Operators that cannot run without a 3D view or a modal drag (checked in the GUI tests instead).
NOT_HEADLESS = {
    "spacetime_sketch.turn_can": "a drag around a dial in a 3D view (gui_test_twist_dial.py)",
    "spacetime_sketch.look_through_camera": "a 3D view to look through",
    "spacetime_sketch.live_catch_up": "a modal step the catch-up timer runs in a window (gui_test_live_watch.py)",
}
CHAIN = [(0, 0, 0), (0, 0.3, 0), (0, 0.6, 0), (0, 0.9, 0), (0, 1.2, 0)]


def quick_start_scene(scene_frames=(1, 250)):
    """A chain Rig through an orthographic camera, Quick Start on it (frame 1), and the recorded arc
    drawn on its Path layer with its pen timing, not baked yet. Returns (scene, arm, gp, name)."""
    scene = U.new_scene()
    scene.frame_start, scene.frame_end = scene_frames
    scene.frame_current = 1
    U.add_camera(orthographic=True)
    arm = U.add_chain("Rig", CHAIN)
    U.pose_mode_with(arm, set())
    bpy.ops.object.mode_set(mode='OBJECT')
    name, gp, _ = quick.quick_start(bpy.context, arm)
    points, delta_time = U.recorded_stroke("arc_steady")
    S.draw(gp.name, "Path", 1, points)
    drawing = gp.data.layers["Path"].frames[0].drawing
    drawing.attributes.new("delta_time", 'FLOAT', 'POINT').data.foreach_set("value", np.asarray(delta_time, np.float32))
    bpy.context.view_layer.objects.active = gp
    gp.data.layers.active = gp.data.layers["Path"]
    return scene, arm, gp, name


class Layout:
    """A stand-in for UILayout that notes every label's text (and makes itself for every sub-layout)."""

    def __init__(self, seen):
        object.__setattr__(self, "_seen", seen)

    def __getattr__(self, name):
        def call(*args, **kw):
            if name == "label":
                self._seen.append(kw.get("text", args[0] if args else ""))
            return Layout(self._seen)
        return call

    def __setattr__(self, name, value):
        pass


def panels():
    return [cls for cls in bpy.types.Panel.__subclasses__() if cls.__name__.startswith("SPACETIME_SKETCH_PT_")]


def draw_panels(seen, drawn):
    """Every panel of the add-on whose poll passes drawn into the stand-in layout."""
    for cls in panels():
        if hasattr(cls, "poll") and not cls.poll(bpy.context):
            continue

        class Self:
            layout = Layout(seen)
        cls.draw(Self(), bpy.context)
        drawn.add(cls.__name__)


def operators():
    """The add-on's operator classes (subclasses of subclasses too)."""
    out, todo = [], list(bpy.types.Operator.__subclasses__())
    while todo:
        cls = todo.pop()
        todo.extend(cls.__subclasses__())
        if getattr(cls, "bl_idname", "").startswith("spacetime_sketch."):
            out.append(cls)
    return out


class Reports(list):
    """Every report an operator of the add-on made, as (kind, text): bpy.ops writes them to sys.stdout
    ("Info: ...", "Warning: ...", "Error: ..."), which pytest's capsys holds."""

    def __init__(self, capsys):
        super().__init__()
        self._capsys = capsys

    def read(self):
        for line in self._capsys.readouterr().out.splitlines():
            kind, sep, text = line.partition(": ")
            if sep and kind in ("Info", "Warning", "Error"):
                self.append(({kind.upper()}, text))
        return self


@pytest.fixture
def reports(capsys):
    return Reports(capsys)


def operator_ids():
    return {cls.bl_idname for cls in operators()}


def test_with_live_on_nothing_asks_for_a_bake(reports):
    seen, drawn, ran = [], set(), set()

    def run(idname, **props):
        group, op = idname.split(".")
        try:
            getattr(getattr(bpy.ops, group), op)(**props)
        except RuntimeError:  # (an error report: collected like the others)
            pass
        ran.add(idname)

    scene, arm, gp, name = quick_start_scene()
    ran.add("spacetime_sketch.quick_start")  # (its report: its own test below runs the operator)
    bpy.context.view_layer.objects.active = arm
    draw_panels(seen, drawn)  # (a Quick Start motion before its first stroke)
    bpy.context.view_layer.objects.active = gp
    run("spacetime_sketch.live_bake")
    item = arm.spacetime_sketch.motions[name]
    assert item.live and item.baked, item.live_error
    # Set Speed and Even Speed: on the stroke's points in edit mode.
    bpy.ops.object.mode_set(mode='EDIT')
    bpy.ops.grease_pencil.select_all(action='SELECT')
    run("spacetime_sketch.set_speed")
    run("spacetime_sketch.even_speed")
    bpy.ops.object.mode_set(mode='OBJECT')
    bpy.context.view_layer.objects.active = arm
    run("spacetime_sketch.bake")
    run("spacetime_sketch.bake_all")
    run("spacetime_sketch.add_layer")
    run("spacetime_sketch.add_wave_layer")
    run("spacetime_sketch.add_can")
    draw_panels(seen, drawn)
    for index in range(len(item.layers)):  # (every layer's rows: the over-sketch with no keys, the wave, the twist)
        item.active_layer = index
        draw_panels(seen, drawn)
    item.active_layer = next(k for k, x in enumerate(item.layers) if x.kind == 'twist')
    run("spacetime_sketch.remove_can")
    run("spacetime_sketch.move_layer", direction="up")
    run("spacetime_sketch.mute_layer")
    run("spacetime_sketch.remove_layer")
    U.pose_mode_with(arm, {"b2", "b3"}, active="b3")
    run("spacetime_sketch.add_secondary_layer")
    run("spacetime_sketch.use_selected_bones")
    run("spacetime_sketch.quick_start")  # (a second motion: the first one's line)
    bpy.ops.object.mode_set(mode='OBJECT')
    bpy.context.view_layer.objects.active = arm
    run("spacetime_sketch.draw_key")
    bpy.ops.object.mode_set(mode='OBJECT')
    bpy.context.view_layer.objects.active = arm
    draw_panels(seen, drawn)
    s = scene.spacetime_sketch
    s.copy_to, s.copy_from = "b1", "b3"
    run("spacetime_sketch.copy_motion")
    run("spacetime_sketch.new_motion")
    run("spacetime_sketch.frame_body")
    run("spacetime_sketch.remove_motion")
    draw_panels(seen, drawn)
    reports.read()
    assert ran | set(NOT_HEADLESS) >= operator_ids(), operator_ids() - ran - set(NOT_HEADLESS)
    assert drawn == {cls.__name__ for cls in panels()}, {cls.__name__ for cls in panels()} - drawn
    said = [text for _, text in reports] + seen
    assert len(reports) >= len(ran) - 2 and any("Live bakes it" in t for t in said), said
    assert not [t for t in said if ASKS_FOR_BAKE.search(t)], [t for t in said if ASKS_FOR_BAKE.search(t)]


def test_with_live_off_the_messages_say_to_press_bake(reports):
    scene, arm, gp, name = quick_start_scene()
    bpy.context.view_layer.objects.active = gp
    bpy.ops.spacetime_sketch.live_bake()
    arm.spacetime_sketch.motions[name].live = False
    bpy.context.view_layer.objects.active = arm
    bpy.ops.spacetime_sketch.add_wave_layer()
    bpy.ops.spacetime_sketch.add_can()
    bpy.ops.object.mode_set(mode='OBJECT')
    bpy.context.view_layer.objects.active = arm
    bpy.ops.spacetime_sketch.draw_key()
    asks = [text for _, text in reports.read() if ASKS_FOR_BAKE.search(text)]
    assert len(asks) == 3, [text for _, text in reports]


def test_the_first_bake_of_a_quick_start_motion_plays_as_drawn():
    scene, arm, gp, name = quick_start_scene(scene_frames=(1, 250))
    assert bpy.ops.spacetime_sketch.live_bake() == {'FINISHED'}
    item = arm.spacetime_sketch.motions[name]
    first, last = item.baked_frames
    assert (first, last) != (1, 250) and first == 1 and last > 10
    assert (scene.frame_start, scene.frame_end) == (first, last)  # (playback ends where the motion does)
    # The panel shows the motion's frames beside the scene's.
    seen = []
    draw_panels(seen, set())
    assert f"Frames {first}-{last} (scene {first}-{last})" in seen, seen
    # Later bakes leave the scene's range alone, and the panel says so.
    scene.frame_end = 250
    U.addon("operations").rebake(bpy.context, arm, name)
    assert (scene.frame_start, scene.frame_end) == (1, 250)
    seen = []
    draw_panels(seen, set())
    assert f"Frames {first}-{last} (scene 1-250)" in seen, seen


def test_the_scene_range_is_set_only_for_the_scenes_only_motion_and_said():
    scene, arm, gp, name = quick_start_scene(scene_frames=(1, 250))
    other = U.add_chain("Other", CHAIN, location=(0, 3, 0))
    U.add_stroke("Stroke", S.arc())
    U.bake(stroke="Stroke", armature="Other", from_bone="b0", to_bone="b3")
    bpy.context.view_layer.objects.active = gp
    assert bpy.ops.spacetime_sketch.live_bake() == {'FINISHED'}
    assert (scene.frame_start, scene.frame_end) == (1, 250)  # (another motion plays over the scene's frames)
    assert other.spacetime_sketch.motions


def test_the_status_line_says_the_scene_range_was_set(reports):
    scene, arm, gp, name = quick_start_scene(scene_frames=(1, 250))
    assert bpy.ops.spacetime_sketch.live_bake() == {'FINISHED'}
    last = arm.spacetime_sketch.motions[name].baked_frames[1]
    assert any(f"playback range set to the motion's, 1-{last} (was 1-250)" in text for _, text in reports.read()), \
        reports


def test_a_slower_redraw_is_not_refused_while_the_scene_follows_the_motion():
    """(the scene's range is the first bake's: a drawing taking longer moves its end with it, until
    the range is changed by hand)"""
    scene, arm, gp, name = quick_start_scene(scene_frames=(1, 250))
    assert bpy.ops.spacetime_sketch.live_bake() == {'FINISHED'}
    first_end = scene.frame_end
    drawing = gp.data.layers["Path"].frames[0].drawing
    times = G_attribute(drawing)
    drawing.attributes["delta_time"].data.foreach_set("value", (1.5 * times).astype(np.float32))  # (drawn slower)
    assert bpy.ops.spacetime_sketch.live_bake() == {'FINISHED'}
    item = arm.spacetime_sketch.motions[name]
    assert item.live_error == "" and scene.frame_end == item.baked_frames[1] > first_end + 5
    # Changed by hand: left alone (a drawing past its end is refused, as for any motion).
    scene.frame_end = 200
    drawing.attributes["delta_time"].data.foreach_set("value", times.astype(np.float32))
    assert bpy.ops.spacetime_sketch.live_bake() == {'FINISHED'}
    assert (scene.frame_start, scene.frame_end) == (1, 200) and item.baked_frames[1] == first_end


def G_attribute(drawing):
    values = np.empty(len(drawing.attributes["delta_time"].data), np.float32)
    drawing.attributes["delta_time"].data.foreach_get("value", values)
    return values


def test_a_stroke_drawn_in_bursts_says_so_in_the_panel():
    """(issue 20, point 6: a stroke whose bursts hold most of its time is timed by arc length, and
    the panel says so under the base's stroke until a bake times it by the pen again)"""
    scene = U.new_scene()
    scene.frame_start, scene.frame_end = 1, 250
    U.add_camera(orthographic=True)
    arm = U.add_chain("Rig", CHAIN)
    for name, noted in (("hops2_bursty", True), ("hops2_steady", False)):
        points, delta_time = U.recorded_stroke(name)
        stroke = U.add_stroke(name, points, delta_time)
        summary = U.addon("operations").bake_new(bpy.context, stroke.name, "Rig", "b0", "b3", motion=name)
        item = arm.spacetime_sketch.motions[name]
        assert item.baked_notice == summary.timing_notice and bool(item.baked_notice) == noted, item.baked_notice
        arm.spacetime_sketch.active_motion = list(arm.spacetime_sketch.motions.keys()).index(name)
        bpy.context.view_layer.objects.active = arm
        seen = []
        draw_panels(seen, set())
        shown = " ".join(seen)  # (the notice wrapped to the sidebar's width)
        assert ("Timed by arc length: the pen's times came in bursts" in shown) == noted, seen
        assert not noted or summary.timing_notice in shown

"""In Blender's GUI (issue 14, point 3): the overlay's pixels where the motion says. A chain baked
along a two-hop pen stroke (path, bounce and contacts), looked at through the bake's camera: with
Show Line on, the screenshot has the line of action's colour along the line the overlay lifted (its
joints projected by the view), the ticks' colours at the path's centres, and the contacts' marks;
with it off, none of those, and no draw handler at all."""

import bpy
import numpy as np

import blender_util as U
import gui_util as G
from gui_util import view3d

LIVE = {"error": None, "checks": {}}
FRAME = 40


def build():
    for obj in list(bpy.data.objects):  # (not U.new_scene(): the window's screen must stay)
        bpy.data.objects.remove(obj)
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, 120
    cam = U.add_camera(orthographic=True)
    scene.camera = cam
    points, delta_time = U.recorded_stroke("hops2_steady")
    U.add_stroke("Stroke", points, delta_time)
    U.add_chain("Rig", [(0, 0, 0), (0, 0.3, 0), (0, 0.6, 0), (0, 0.9, 0), (0, 1.2, 0)])
    summary = U.bake(stroke="Stroke", armature="Rig", from_bone="b0", to_bone="b3")
    bpy.data.objects["Stroke"].hide_set(True)  # (only the overlay's lines in the picture)
    scene.frame_set(FRAME)
    return summary


def near(shot, xy, colour, radius=3):
    """Whether a pixel within `radius` of screen point xy has about that colour (the overlay draws
    in display colours; 60 levels apart at most per channel)."""
    x, y = xy
    patch = shot[max(0, y - radius):y + radius + 1, max(0, x - radius):x + radius + 1].astype(int)
    want = np.round(np.array(colour[:3]) * 255)
    return bool((np.abs(patch - want).max(axis=2) < 60).any())


def live():
    return G.guarded(LIVE, _live())


def _live():
    checks = LIVE["checks"]
    overlay = U.addon("overlay")
    yield from G.ready()
    window, area, region = view3d()
    with G.in_view():
        summary = build()
        bpy.ops.view3d.view_camera()
        bpy.ops.view3d.view_center_camera()
    yield from G.park()
    yield from G.redrawn()
    scene = bpy.context.scene
    checks["active on"] = overlay.active()
    shown = overlay.shown("Rig", "b0-b3")
    height = window.height
    line = shown.at(FRAME)
    # Points along the line of action (between its joints) and the path's ticks, on screen.
    along = np.concatenate([a + np.linspace(0.15, 0.85, 4)[:, None] * (b - a) for a, b in zip(line[:-1], line[1:])])
    checks["line px"] = G.on_screen(along, region, height)
    first = summary.frames[0]
    ticks = {}
    checks["behaviours"] = {b: shown.behaviours.count(b) for b in set(shown.behaviours)}
    for behaviour in set(shown.behaviours):
        # (ticks away from the line of action and from the contacts' marks)
        frames = [k for k, b in enumerate(shown.behaviours) if b == behaviour and abs(k + first - FRAME) > 6
                  and all(abs(k + first - c) > 3 for c in shown.contacts)]
        if len(frames) >= 8:
            ticks[behaviour] = G.on_screen(shown.centre_ws[frames[len(frames) // 2: len(frames) // 2 + 3]], region,
                                         height)
    checks["ticks px"] = ticks
    checks["contacts px"] = G.on_screen(shown.centre_ws[[int(round(c)) - first for c in shown.contacts]], region, height)
    checks["on"] = G.screenshot("overlay-on")
    # The path's batches made once per bake, not per redraw: three frames drawn, none made; a re-bake
    # then makes them once.
    made = []
    original = overlay._batches
    overlay._batches = lambda entry: made.append(1) or original(entry)
    try:
        for frame in (FRAME + 5, FRAME + 10, FRAME + 15):
            scene.frame_set(frame)
            yield from G.redrawn(1)
        checks["batches made over 3 redraws"] = len(made)
        U.addon("operations").rebake(bpy.context, bpy.data.objects["Rig"], "b0-b3")
        for frame in (FRAME + 5, FRAME):
            scene.frame_set(frame)
            yield from G.redrawn(1)
        checks["batches made after a re-bake"] = len(made)
    finally:
        overlay._batches = original
    scene.spacetime_sketch.show_line = False
    yield from G.redrawn()
    checks["active off"] = overlay.active()
    checks["off"] = G.screenshot("overlay-off")
    scene.spacetime_sketch.show_line = True
    yield from G.redrawn()
    # What a file opened does (the load handler): nothing kept of the bake; the motion is solved
    # again for the overlay, writing nothing, and drawn.
    keys = U.all_keys(bpy.data.objects["Rig"])
    overlay._loaded(None)
    checks["shown after load"] = overlay.shown("Rig", "b0-b3")
    checks["refilled"] = (yield from G.until(lambda: overlay.shown("Rig", "b0-b3") is not None, "the overlay refilled",
                                             must=False))
    yield from G.redrawn()
    checks["after load"] = G.screenshot("overlay-after-load")
    after = U.all_keys(bpy.data.objects["Rig"])
    checks["keys kept"] = after.keys() == keys.keys() and all(np.array_equal(after[k], keys[k]) for k in keys)
    # The armature hidden: nothing of its motion drawn.
    bpy.data.objects["Rig"].hide_set(True)
    yield from G.redrawn()
    checks["hidden"] = G.screenshot("overlay-rig-hidden")
    bpy.data.objects["Rig"].hide_set(False)
    yield from G.redrawn()


def live_checks():
    return G.checks(LIVE)


def overlay_colours():
    return U.addon("overlay").LINE, U.addon("overlay").BEHAVIOUR, U.addon("overlay").CONTACT


def test_the_line_of_action_is_drawn_where_the_motion_says_and_not_when_off():
    c = live_checks()
    line, _, _ = overlay_colours()
    assert c["active on"] and not c["active off"]
    on = [near(c["on"], xy, line) for xy in c["line px"] if xy is not None]
    off = [near(c["off"], xy, line) for xy in c["line px"] if xy is not None]
    assert len(on) >= 10 and sum(on) >= 0.9 * len(on), on
    assert not any(off), off


def test_the_paths_batches_are_made_once_per_bake_not_per_redraw():
    c = live_checks()
    assert c["batches made over 3 redraws"] == 0
    assert c["batches made after a re-bake"] == 1


def test_nothing_is_drawn_of_a_hidden_armatures_motion():
    c = live_checks()
    line, behaviour, contact = overlay_colours()
    assert not any(near(c["hidden"], xy, line) for xy in c["line px"] if xy is not None)
    for name, points in c["ticks px"].items():
        assert not any(near(c["hidden"], xy, behaviour[name]) for xy in points), name
    assert not any(near(c["hidden"], xy, contact, radius=4) for xy in c["contacts px"])


def test_after_a_file_is_opened_the_line_is_drawn_again_with_nothing_written():
    c = live_checks()
    line, _, _ = overlay_colours()
    assert c["shown after load"] is None and c["refilled"] and c["keys kept"]
    again = [near(c["after load"], xy, line) for xy in c["line px"] if xy is not None]
    assert len(again) >= 10 and sum(again) >= 0.9 * len(again), again


def test_the_path_ticks_are_coloured_by_behaviour_and_the_contacts_marked():
    c = live_checks()
    _, behaviour, contact = overlay_colours()
    assert c["ticks px"], c["behaviours"]
    for name, points in c["ticks px"].items():
        assert points and all(near(c["on"], xy, behaviour[name]) for xy in points), name
        assert not any(near(c["off"], xy, behaviour[name]) for xy in points), name
    assert c["contacts px"] and all(near(c["on"], xy, contact, radius=4) for xy in c["contacts px"])
    assert not any(near(c["off"], xy, contact, radius=4) for xy in c["contacts px"])

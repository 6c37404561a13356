"""Rigify's neck and head (spines.super_head) baked on their controls (issue 12, point 3), in real
Blender through the installed extension, on the rigs Rigify generates from its Human, Wolf, Cat,
Bird and Shark metarigs (their faces left out).

The line is named by its DEF bones (on the Human `DEF-spine.004`..`DEF-spine.006`: the neck's two
bones, then the head), its ORG bones, or its controls (`neck`..`head`). Its controls hang from
mechanism bones that follow torso's rotation at a driven influence (neck_follow, head_follow) and
the neck's middle joint is a tweak riding on a Stretch To: the bake solves the visible line as a
plain chain held at the neck's base, then sets the neck (rotation, stretch), the head (rotation,
scale) and the middle tweaks (location) frame by frame through Blender's own evaluation of the rig.
Checked here on Blender's evaluation of the whole rig: the DEF joints on the solved chain within
0.5% of the line's length at every frame, and on the key lines drawn at the key frames; nothing but
those controls keyed, nothing else changed; a body that moves (the spine keyed) carried along; a
space-time curve, and a control moved by a constraint, refused in one line, nothing written.

Spaces: _as armature space, _ws world, _vp the camera's view plane (as rig_util projects).
"""

import bpy
import numpy as np
import pytest

import blender_util as U
import rig_util as R
from sketch_util import distance_to_polyline
from test_rigify_controls import EXACT, keyed_bones, rig_state

FRAMES = (1, 40)
KEY_FRAMES = (1, 20, 40)
KINDS = ["human", "wolf", "cat", "bird", "shark"]
BENDS = (0.7, -0.9, 0.4)  # per key frame: the key line's bend (radians over its length), a nod


class Neck:
    """A character's neck and head: the metarig's bones base to head, the DEF bones, the controls
    keyed (neck, the middle tweaks, head), and the three ways to name the line."""

    def __init__(self, rig, chain):
        self.deform = ["DEF-" + b for b in chain]
        self.joints = [(b, "head") for b in self.deform] + [(self.deform[-1], "tail")]
        tweak = "tweak_" + chain[0].split(".")[0]
        middles = [tweak + "." + b.split(".")[1] if "." in b else "tweak_" + b for b in chain[1:-1]]
        assert all(m in rig.pose.bones for m in middles), middles
        self.controls = ["neck"] + middles + ["head"]
        self.lines = {"def-bones": (self.deform[0], self.deform[-1]),
                      "org-bones": ("ORG-" + chain[0], "ORG-" + chain[-1]),
                      "controls": ("neck", "head")}


def character(kind="human"):
    scene = U.new_scene()
    scene.frame_start, scene.frame_end = FRAMES
    rig = R.generate_rigify(f"armature_{kind}_metarig_add", without_face=True)
    (chain,) = R.rigify_parts(bpy.data.objects["Metarig"])["spines.super_head"]
    return rig, Neck(rig, chain)


def neck_rest_ws(rig, neck):
    m = np.array(rig.matrix_world, dtype=np.float64)
    return R.chain_rest_as(rig, neck.deform) @ m[:3, :3].T + m[:3, 3]


def shot(rig, neck):
    """An orthographic camera from the character's side and three key lines from the neck's base,
    each bent in the view plane (the head nodding)."""
    rest_ws = neck_rest_ws(rig, neck)
    view = R.view_direction(rest_ws, (1.0, 0.0, 0.0), tilt=0.0)
    cam = R.add_fitted_camera(rest_ws, view, orthographic=True)
    return cam, R.draw_bent_key_lines(rest_ws, view, KEY_FRAMES, BENDS)


def bake(line, **settings):
    return U.bake(stroke="Stroke", armature="Rig", from_bone=line[0], to_bone=line[1], frames=FRAMES, **settings)


def neck_off(rig, neck, cam, summary):
    """Per frame: the DEF joints (Blender's evaluation of the whole rig) against the solved chain,
    over the line's rest length; and the joints in the (orthographic) camera's view plane."""
    frames = range(FRAMES[0], FRAMES[1] + 1)
    _, cams, joints_as = R.joints_vp(rig, cam, frames, neck.joints)
    size = sum(rig.data.bones[b].length for b in neck.deform)
    off = np.linalg.norm(joints_as - np.asarray(summary.joints_as), axis=2).max(axis=1) / size
    m = np.array(rig.matrix_world, dtype=np.float64)
    joints_vp = np.array([R.to_view_plane(c, j @ m[:3, :3].T + m[:3, 3], True) for c, j in zip(cams, joints_as)])
    return off, joints_vp


def assert_on_key_lines(cam, lines, joints_vp):
    world_from_camera = R.camera_matrix(cam)
    for frame, line_ws in zip(KEY_FRAMES, lines):
        line_vp = R.to_view_plane(world_from_camera, line_ws, True)
        gaps = distance_to_polyline(joints_vp[frame - FRAMES[0]], line_vp)
        assert gaps.max() < EXACT * R.polyline_length(line_vp), (frame, gaps)


@pytest.mark.parametrize("which", ["def-bones", "org-bones", "controls"])
@pytest.mark.parametrize("kind", KINDS)
def test_the_neck_and_head_bake_on_their_controls_and_follow_the_key_lines(kind, which):
    rig, neck = character(kind)
    cam, lines = shot(rig, neck)
    before = rig_state(rig, keyed=neck.controls)
    summary = bake(neck.lines[which], bone_stretch="stretch")
    assert summary.chain == neck.controls, summary.chain
    assert keyed_bones(rig) == set(neck.controls), keyed_bones(rig)
    assert summary.changed_settings == {}
    assert rig_state(rig, keyed=neck.controls) == before
    assert any(f"keyed the controls {', '.join(neck.controls)}" in n and "Blender's evaluation" in n
               for n in summary.notes), summary.notes
    # The neck and head keep rotation and scale keys; the middle tweaks location keys only.
    paths = {path for path, _ in U.all_keys(rig)}
    for control in neck.controls:
        kinds = {p.rsplit(".", 1)[1] for p in paths if f'"{control}"' in p}
        assert kinds == ({"location"} if control.startswith("tweak") else {"rotation_quaternion", "scale"}), \
            (control, kinds)
    off, joints_vp = neck_off(rig, neck, cam, summary)
    tip = joints_vp[:, -1]
    assert np.ptp(tip, axis=0).max() > 0.3 * np.ptp(joints_vp[0], axis=0).max()  # the head really nods
    assert off.max() < EXACT, off.max()
    assert_on_key_lines(cam, lines, joints_vp)


def test_a_moving_body_carries_the_neck_and_the_rebake_is_identical():
    """The chest turns (keys on its FK control): the neck's base goes with it, and the neck and head
    still lie on the solved chain; baking again with nothing changed writes the same keys."""
    rig, neck = character()
    cam, lines = shot(rig, neck)
    chest = rig.pose.bones["spine_fk.003"]
    for frame, angle in ((1, 0.0), (40, 0.35)):
        chest.rotation_quaternion = (np.cos(angle / 2), np.sin(angle / 2), 0.0, 0.0)
        chest.keyframe_insert("rotation_quaternion", frame=frame)
    summary = bake(neck.lines["def-bones"])
    assert any("moves over the motion's frames" in n for n in summary.notes), summary.notes
    off, joints_vp = neck_off(rig, neck, cam, summary)
    assert off.max() < EXACT, off.max()
    first = R.key_snapshot(rig)
    bake(neck.lines["def-bones"])
    again = R.key_snapshot(rig)
    assert again.keys() == first.keys()
    for channel in first:
        for prop in R.KEY_FLOATS + R.KEY_ENUMS:
            np.testing.assert_array_equal(again[channel][prop], first[channel][prop], err_msg=str(channel))


def test_sparse_keys_on_the_neck_stay_on_the_solved_chain():
    rig, neck = character()
    cam, _ = shot(rig, neck)
    summary = bake(neck.lines["controls"], keys="sparse")
    assert keyed_bones(rig) == set(neck.controls)
    counts = [len(fc.keyframe_points) for fc in R.fcurves(rig)]
    assert max(counts) < FRAMES[1] - FRAMES[0] + 1, counts
    off, _ = neck_off(rig, neck, cam, summary)
    assert off.max() < 0.02, off.max()


def test_a_space_time_curve_on_the_neck_is_refused():
    rig, neck = character()
    shot(rig, neck)
    bpy.data.objects.remove(bpy.data.objects["Stroke"])
    U.add_stroke("Stroke", neck_rest_ws(rig, neck) + np.array([0.0, 0.0, 0.3]))
    R.refused(rig, lambda: bake(neck.lines["def-bones"]), "turn about the neck's base", "draw them as key lines")


def test_a_control_moved_by_a_constraint_is_refused_and_nothing_is_written():
    """A head aimed by the animator's own Damped Track: the bake cannot set it, and says so."""
    rig, neck = character()
    shot(rig, neck)
    con = rig.pose.bones["head"].constraints.new('DAMPED_TRACK')
    con.target, con.subtarget = rig, "torso"
    R.refused(rig, lambda: bake(neck.lines["org-bones"]), "'head'", "DAMPED_TRACK")


def test_bake_all_bakes_the_spine_before_the_neck_it_carries():
    """Two motions of one rig, stored neck first: Bake All bakes the spine first (it keys the bones
    the neck hangs from), so with the spine's key lines redrawn the neck still lies on its solved
    chain at every frame; and two motions keying the same controls are refused, nothing written."""
    rig, neck = character()
    cam, _ = shot(rig, neck)
    spine = ["DEF-spine", "DEF-spine.001", "DEF-spine.002", "DEF-spine.003"]
    m = np.array(rig.matrix_world, dtype=np.float64)
    spine_ws = R.chain_rest_as(rig, spine) @ m[:3, :3].T + m[:3, 3]
    view = R.view_direction(neck_rest_ws(rig, neck), (1.0, 0.0, 0.0), tilt=0.0)
    R.draw_bent_key_lines(spine_ws, view, KEY_FRAMES, (0.2, -0.2, 0.1), stroke="Spine")
    bake(neck.lines["controls"], motion="neck")
    U.bake(stroke="Spine", armature="Rig", from_bone=spine[0], to_bone=spine[-1], frames=FRAMES, motion="spine")
    assert [mo.name for mo in U.addon("store").read(rig)] == ["neck", "spine"]
    R.draw_bent_key_lines(spine_ws, view, KEY_FRAMES, (0.6, -0.5, 0.4), stroke="Spine")  # the spine redrawn
    summaries = U.addon("operations").rebake_all(bpy.context, [rig])
    assert [s.motion for s in summaries] == ["spine", "neck"]
    off, _ = neck_off(rig, neck, cam, summaries[1])
    assert off.max() < EXACT, off.max()
    # A third motion keying the neck's controls again (named by its DEF bones) is refused by Bake All.
    bake(neck.lines["def-bones"], motion="again")
    before = R.key_snapshot(rig)
    with pytest.raises(U.addon("errors").BakeError, match="motions 'neck' and 'again' of armature 'Rig' both key bone"):
        U.addon("operations").rebake_all(bpy.context, [rig])
    assert R.key_snapshot(rig).keys() == before.keys()

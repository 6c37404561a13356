"""Rigify's tail baked on its controls (issue 12, point 3), in real Blender through the installed
extension, on the rigs Rigify generates from its Shark, Wolf, Cat and Bird metarigs (their faces
left out, which take most of the generation time and play no part here).

The tail is named by its deform bones (on the Shark `DEF-spine`..`DEF-spine.002`, tip to base), its
ORG bones or its controls (`spine.002`..`spine`, base to tip). Its controls curl: each copies its
parent's local rotation before its own (Copy Rotation, Before Original: X and Z on the Shark, Wolf
and Bird, every axis on the Cat). The bake solves the controls' line as a plain chain, its base held
at the body, and keys each control's own rotation with its parent's curl taken out; Blender's own
evaluation of the whole rig (curl, tweaks, ORG Stretch To, DEF Copy Transforms) then puts the DEF
tail's joints on the solved chain within 0.5% of its length at every frame, and on the key lines
drawn at the key frames. Nothing but the controls is keyed, nothing is changed; a curl at partial
influence or an animated master is refused in one line, leaving the file as it was.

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
KINDS = ["shark", "wolf", "cat", "bird"]  # the metarigs with a tail (spines.basic_tail)
CURLS = (0.9, -1.3, 0.6)  # per key frame: the key line's bend (radians over its length), a wag


class Tail:
    """A character's tail: its controls base to tip (named as the metarig's bones), its DEF bones
    tip to base (as the DEF chain runs), its joints as (bone, end) tip first, and the three ways to
    name it."""

    def __init__(self, chain):
        self.controls = list(chain)
        self.deform = ["DEF-" + b for b in reversed(chain)]
        self.joints = [(b, "head") for b in self.deform] + [(self.deform[-1], "tail")]
        self.lines = {"def-bones": (self.deform[0], self.deform[-1]),
                      "org-bones": ("ORG-" + chain[-1], "ORG-" + chain[0]),
                      "controls": (chain[0], chain[-1])}


def character(kind="shark"):
    """The rig Rigify generates from a metarig (its face left out), and its tail."""
    scene = U.new_scene()
    scene.frame_start, scene.frame_end = FRAMES
    rig = R.generate_rigify(f"armature_{kind}_metarig_add", without_face=True)
    (chain,) = R.rigify_parts(bpy.data.objects["Metarig"])["spines.basic_tail"]
    return rig, Tail(chain)


def tail_rest_ws(rig, tail):
    """The tail's rest joints, base to tip, in world space."""
    bones = rig.data.bones
    joints_as = [bones[c].head_local for c in tail.controls] + [bones[tail.controls[-1]].tail_local]
    return np.array([rig.matrix_world @ j for j in joints_as])


def shot(rig, tail):
    """An orthographic camera across the tail (from above it, tilted) and three key lines, each
    from the tail's base, bent sideways in the view plane (the tail wagging): base to tip, as its
    controls run."""
    rest_ws = tail_rest_ws(rig, tail)
    view = R.view_direction(rest_ws, (1.0, 0.0, 0.0), tilt=0.0)
    cam = R.add_fitted_camera(rest_ws, view, orthographic=True, up_ws=(0, 1, 0))
    return cam, R.draw_bent_key_lines(rest_ws, view, KEY_FRAMES, CURLS)


def bake(line, **settings):
    return U.bake(stroke="Stroke", armature="Rig", from_bone=line[0], to_bone=line[1], frames=FRAMES, **settings)


def tail_off(rig, tail, cam, summary):
    """Per frame: the DEF tail's joints (Blender's evaluation of the whole rig) against the solved
    chain, in 3D, over the tail's rest length; and the joints, base first, in the (orthographic)
    camera's view plane."""
    frames = range(FRAMES[0], FRAMES[1] + 1)
    _, cams, joints_as = R.joints_vp(rig, cam, frames, tail.joints)
    joints_as = joints_as[:, ::-1]  # base to tip, as the controls' line (the solve's) runs
    size = sum(rig.data.bones[b].length for b in tail.deform)
    off = np.linalg.norm(joints_as - np.asarray(summary.joints_as), axis=2).max(axis=1) / size
    m = np.array(rig.matrix_world, dtype=np.float64)
    joints_vp = np.array([R.to_view_plane(c, j @ m[:3, :3].T + m[:3, 3], True) for c, j in zip(cams, joints_as)])
    return off, joints_vp


@pytest.mark.parametrize("which", ["def-bones", "org-bones", "controls"])
@pytest.mark.parametrize("kind", KINDS)
def test_the_tail_bakes_on_its_controls_and_its_deform_joints_follow_the_key_lines(kind, which):
    rig, tail = character(kind)
    cam, lines = shot(rig, tail)
    before = rig_state(rig, keyed=tail.controls)
    summary = bake(tail.lines[which], bone_stretch="stretch")
    assert summary.chain == tail.controls, summary.chain
    assert keyed_bones(rig) == set(tail.controls), keyed_bones(rig)
    assert summary.changed_settings == {}
    assert rig_state(rig, keyed=tail.controls) == before
    assert any(f"keyed the controls {', '.join(tail.controls)}" in n and "curl" in n for n in summary.notes), \
        summary.notes
    # No location keys: the tail turns about its base, which the body holds.
    paths = {path for path, _ in U.all_keys(rig)}
    assert not any(p.endswith(".location") for p in paths), paths
    off, joints_vp = tail_off(rig, tail, cam, summary)
    # The tail really wags (the test could not pass with the rig at rest)...
    tip = joints_vp[:, -1]
    assert np.ptp(tip, axis=0).max() > 0.3 * np.ptp(joints_vp[0], axis=0).max()
    # ...Blender's evaluation of its deform bones is the solved chain at every frame...
    assert off.max() < EXACT, off.max()
    # ...and at each key frame the joints lie on the key line drawn there (base to tip).
    world_from_camera = R.camera_matrix(cam)
    for frame, line_ws in zip(KEY_FRAMES, lines):
        line_vp = R.to_view_plane(world_from_camera, line_ws, True)
        gaps = distance_to_polyline(joints_vp[frame - FRAMES[0]], line_vp)
        assert gaps.max() < EXACT * R.polyline_length(line_vp), (frame, gaps)


def test_a_curl_at_partial_influence_is_refused():
    rig, tail = character()
    shot(rig, tail)
    rig.pose.bones["spine.001"].constraints[0].influence = 0.5
    R.refused(rig, lambda: bake(tail.lines["def-bones"]), "spine.001", "50%", "full influence only")


def test_a_space_time_curve_on_the_tail_is_refused():
    """The tail cannot travel (the body holds its base): a stroke that would carry it is refused."""
    rig, tail = character()
    shot(rig, tail)
    bpy.data.objects.remove(bpy.data.objects["Stroke"])
    U.add_stroke("Stroke", tail_rest_ws(rig, tail) + np.array([0.0, 0.0, 0.3]))
    R.refused(rig, lambda: bake(tail.lines["def-bones"]), "'spine.002'..'spine' turns about its base",
              "draw it as key lines")


def test_a_curled_master_is_taken_into_account():
    """The master curls the whole tail: its pose (constant) enters the first control's curl."""
    rig, tail = character()
    cam, _ = shot(rig, tail)
    rig.pose.bones["spine_master.002"].rotation_quaternion = (0.97, 0.12, 0.1, 0.18)
    summary = bake(tail.lines["def-bones"])
    off, _ = tail_off(rig, tail, cam, summary)
    assert off.max() < EXACT, off.max()


def test_an_animated_master_is_refused_and_nothing_is_written():
    rig, tail = character()
    shot(rig, tail)
    rig.pose.bones["spine_master.002"].keyframe_insert("rotation_quaternion", frame=1)

    def keys():
        return {channel: values.tolist() for channel, values in U.all_keys(rig).items()}
    before = keys(), rig_state(rig)
    with pytest.raises(U.addon("errors").BakeError) as info:
        bake(tail.lines["controls"])
    text = str(info.value)
    assert "\n" not in text and "'spine_master.002', which has keys on its rotation_quaternion" in text, text
    assert (keys(), rig_state(rig)) == before


def test_sparse_keys_on_the_tail_stay_on_the_solved_chain():
    rig, tail = character()
    cam, _ = shot(rig, tail)
    summary = bake(tail.lines["def-bones"], keys="sparse")
    assert keyed_bones(rig) == set(tail.controls)
    counts = [len(fc.keyframe_points) for fc in R.fcurves(rig)]
    assert max(counts) < FRAMES[1] - FRAMES[0] + 1, counts   # really sparse
    off, _ = tail_off(rig, tail, cam, summary)
    assert off.max() < 0.02, off.max()

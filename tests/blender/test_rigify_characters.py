"""Issue 12, point 3: the rigs Rigify generates from its Human, Wolf, Cat, Bird and Shark metarigs
(their faces left out: they take most of the generation time, 45-62 s, and play no part here), in
real Blender through the installed extension. On each character:

- its spine (spines.basic_spine), named by its DEF bones, is keyed on torso (location) and its FK
  controls only, and Blender's evaluation of the whole rig puts the DEF joints on the drawn line
  within 0.5% of its length at every frame;
- an FK limb (the Human's arm, the Wolf's and Cat's front paw, the Bird's leg), switched to FK and
  named by its ORG bones, is keyed on its FK controls only, its DEF joints on the line the same way;
The tails (spines.basic_tail) are test_rigify_tail's, the neck and head (spines.super_head)
test_rigify_neck's. Nothing but the keyed controls changes.

Spaces: _as armature space, _ws world, _vp the camera's view plane (as rig_util projects).
"""

import bpy
import numpy as np
import pytest

import blender_util as U
import rig_util as R
from test_rigify_controls import EXACT, keyed_bones, rig_state

FRAMES = (1, 24)
KINDS = ["human", "wolf", "cat", "bird", "shark"]
LIMBS = {"human": "limbs.arm", "wolf": "limbs.front_paw", "cat": "limbs.front_paw", "bird": "limbs.paw"}


def character(kind):
    """The rig Rigify generates from a metarig (its face left out), and the metarig's parts."""
    scene = U.new_scene()
    scene.frame_start, scene.frame_end = FRAMES
    rig = R.generate_rigify(f"armature_{kind}_metarig_add", without_face=True)
    return rig, R.rigify_parts(bpy.data.objects["Metarig"])


def bake(first, last, **settings):
    return U.bake(stroke="Stroke", armature="Rig", from_bone=first, to_bone=last, frames=FRAMES, **settings)


def on_the_line(rig, visible, summary, cam, stroke_ws, tip=None):
    """Blender's evaluation of the whole rig at every frame: the visible joints (heads of `visible`,
    then the tail of `tip`, by default the last one) against the solved chain in 3D (over its rest
    length) and against the drawn line in the view plane (over the stroke's projected length); and
    the joints in the view plane."""
    joints = [(b, "head") for b in visible] + [(tip or visible[-1], "tail")]
    frames = range(FRAMES[0], FRAMES[1] + 1)
    joints_vp, cams, joints_as = R.joints_vp(rig, cam, frames, joints)
    size = sum(rig.data.bones[b].length for b in visible)
    to_solved = np.linalg.norm(joints_as - np.asarray(summary.joints_as), axis=2) / size
    to_line, to_target = R.distances_to_line(joints_vp, cams, stroke_ws, summary.targets_vp)
    return to_solved, to_line, to_target, joints_vp


def shot(rig, visible):
    """A perspective camera across the visible chain's rest line and a recorded pen stroke in front of it."""
    cam, stroke_ws, _ = R.camera_and_stroke(rig, R.chain_rest_as(rig, visible), (1, 0, 0), FRAMES)
    return cam, stroke_ws


def assert_follows(rig, visible, line, keyed, tip=None):
    """Bakes `line` (its two ends) and checks: only `keyed` got keys, nothing else changed, the
    visible chain moves and lies on the drawn line at every frame (exact)."""
    cam, stroke_ws = shot(rig, visible)
    before = rig_state(rig, keyed=keyed)
    summary = bake(*line, bone_stretch="stretch")
    assert summary.chain == keyed, summary.chain
    assert keyed_bones(rig) == set(keyed), keyed_bones(rig)
    assert summary.changed_settings == {}
    assert rig_state(rig, keyed=keyed) == before
    to_solved, to_line, to_target, joints_vp = on_the_line(rig, visible, summary, cam, stroke_ws, tip)
    assert np.linalg.norm(joints_vp[-1] - joints_vp[0], axis=1).max() > 0.05 * np.ptp(joints_vp[0], axis=0).max()
    assert to_solved.max() < EXACT, to_solved.max()
    assert to_target.max() < EXACT, to_target.max()
    assert to_line.max() < EXACT, to_line.max()


@pytest.mark.parametrize("kind", KINDS)
def test_the_spine_of_each_character_follows_the_stroke_on_torso_and_its_fk_controls(kind):
    rig, parts = character(kind)
    (chain,) = parts["spines.basic_spine"]
    visible = ["DEF-" + b for b in chain]
    controls = ["torso"] + [f"spine_fk.{b.split('.')[1]}" if "." in b else "spine_fk" for b in chain]
    assert all(c in rig.pose.bones for c in controls), controls
    assert_follows(rig, visible, (visible[0], visible[-1]), controls)


@pytest.mark.parametrize("kind", sorted(LIMBS))
def test_an_fk_limb_of_each_character_follows_the_stroke_on_its_fk_controls(kind):
    rig, parts = character(kind)
    chain = parts[LIMBS[kind]][0][:3]  # (the Human's upper arm, forearm and hand; a paw's thigh, shin, foot)
    switches = [pb for pb in rig.pose.bones if "IK_FK" in pb.keys()]
    assert switches
    for pb in switches:
        pb["IK_FK"] = 1.0  # FK
    rig.update_tag()
    bpy.context.view_layer.update()
    controls = [b.replace(".L", "_fk.L") for b in chain]
    assert all(c in rig.pose.bones for c in controls), controls
    visible = ["DEF-" + b for b in chain]
    # (a paw's foot deforms in two segments: the limb's tip is the second one's tail)
    tip = visible[-1] + ".001" if visible[-1] + ".001" in rig.data.bones else visible[-1]
    assert_follows(rig, visible, ("ORG-" + chain[0], "ORG-" + chain[-1]), controls, tip)

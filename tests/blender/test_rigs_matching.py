"""Matching checked against Blender's own evaluation, on Rigify's metarigs (shark, wolf, cat, bird,
as shipped with this Blender) and on procedural rigs (non-uniform object scale under a rotated
parent, rolls, inherit settings, a pinned root, a single bone), with still and moving, perspective
and orthographic cameras, strokes in and out of the view plane.

After a bake, at every frame of the range (scene.frame_set, pose bones read with foreach_get):
- the evaluated joints are the core's solved joints (1e-5 of the rig's rest length along the line);
- projected as the core projects, they are the line's targets (1e-3 of the line's projected length)
  in stretch and volume mode; the targets lie on the stroke's projection, at the paper's window
  u = (1 - b) t + b s_i;
- rigid: every bone keeps its length (1e-6, relative, beyond the float error of Blender's own rest
  matrix) and the joints are on the line wherever the line is within reach;
- stretch, orthographic: each bone's depth along the view is its stretch times its rest depth;
- volume: scale x and z are 1/sqrt(y); stretch: x and z stay 1;
- other keys are intact, a second bake is identical bit for bit, quaternions are continuous.

Body lines: the shark's and the wolf's tail tip to head through their root bone (spine.003,
spine.004), whose tail chain points backwards; the wolf's hind leg (thigh.L, not connected, below
spine.005); the cat's spine to head; the bird's left wing from the shoulder (Wing.L starts 0.016 off
the shoulder's tail). Procedural: a zigzag under non-uniform object scale and a rotated parent, a
chain with a bone that does not inherit rotation and others inheriting scale ALIGNED and AVERAGE, a
single bone, a root connected to a posed bone outside the line (pinned at its tail).

Each bake is a new motion made as the command line's `bake` makes it (blender_util.bake), its
summary carrying the core's solution (chain, joint_bones, joints_as, targets_vp).
"""

import dataclasses
from typing import Callable

import bpy
import numpy as np
import pytest
from mathutils import Quaternion

import blender_util as U
import rig_util as R

SCENE_FRAMES = (1, 48)
BAKE_FRAMES = (5, 40)      # keys at 2 and 45 are outside it
TOLERANCE = 0.002          # sparse keys

# --- The cases ---------------------------------------------------------------------------------------

PROCEDURAL_LINES = {
    "zigzag": dict(root="b0", tip="b4", chain=["b0", "b1", "b2", "b3", "b4"], ancestor="b0", gapless=True),
    "inherit": dict(root="b0", tip="b5", chain=["b0", "b1", "b2", "b3", "b4", "b5"], ancestor="b0", gapless=False),
    "single": dict(root="b0", tip="b0", chain=["b0"], ancestor="b0", gapless=True),
    "pinned": dict(root="c0", tip="c2", chain=["c0", "c1", "c2"], ancestor="c0", gapless=True),
}
PROCEDURAL_BUILDERS = {"zigzag": R.add_zigzag, "inherit": R.add_inherit_rig, "single": R.add_single,
                       "pinned": R.add_pinned}


def metarig(line, location=(0, 0, 0), rotation=(0, 0, 0), scale=(1, 1, 1)):
    spec = R.METARIG_LINES[line]
    return lambda: (R.add_metarig(spec["rig"], location, rotation, scale), spec)


def procedural(name):
    return lambda: (PROCEDURAL_BUILDERS[name](), PROCEDURAL_LINES[name])


@dataclasses.dataclass
class Case:
    build: Callable            # () -> (armature object, line dict: root, tip, chain, ancestor, gapless)
    orthographic: bool
    stroke: str                # a recorded stroke or "wave"
    modes: tuple = ("stretch",)
    timing: str = "pen"
    hint: tuple = (0, 0, 1)    # the view goes across the line and across this
    moving: bool = False       # the camera is animated over the range
    tilt: float = 0.0          # the stroke's plane turned away from the view plane (radians)
    joints: str = "length"
    inherit_stretch: bool = False
    keys: str = "every-frame"
    depth_rule: str = "world"  # orthographic stretch: "world" (similarity transforms), "armature"
    pinned: bool = False       # the line's root is connected to a bone outside it


CASES = {
    "shark-persp": Case(metarig("shark", (0.4, -0.6, 0.3), (0.2, -0.1, 0.5), (2, 2, 2)), False, "arc_steady",
                        modes=("stretch", "volume", "rigid")),
    "shark-ortho-arc": Case(metarig("shark"), True, "wave", timing="arc"),
    "wolf-spine-ortho-moving": Case(metarig("wolf-spine", (0, 0.5, 0), (0, 0, -0.4), (1.5, 1.5, 1.5)), True,
                                    "hops2_bursty", moving=True, modes=("stretch", "rigid")),
    "wolf-leg-persp-moving": Case(metarig("wolf-leg"), False, "loops2_steady", hint=(0, 1, 0), moving=True,
                                  modes=("stretch", "volume")),
    "cat-even-ortho": Case(metarig("cat-spine"), True, "wave", timing="index", joints="even",
                           modes=("stretch", "rigid")),
    "bird-wing-persp-tilted": Case(metarig("bird-wing", (0.1, 0.2, 0), (0, 0, 0.3)), False, "arc_bursty", tilt=0.8,
                                   modes=("stretch", "volume", "rigid")),
    "zigzag-persp-moving": Case(procedural("zigzag"), False, "loops2_bursty", moving=True,
                                modes=("stretch", "volume", "rigid")),
    "zigzag-ortho-arc": Case(procedural("zigzag"), True, "wave", timing="arc", depth_rule="armature"),
    "inherit-kept-ortho": Case(procedural("inherit"), True, "arc_steady", inherit_stretch=True,
                               modes=("stretch", "rigid")),
    "inherit-none-persp": Case(procedural("inherit"), False, "hops2_steady", modes=("stretch", "volume")),
    "single-ortho-tilted": Case(procedural("single"), True, "wave", timing="index", tilt=1.0,
                                modes=("stretch", "volume", "rigid")),
    "single-persp-moving": Case(procedural("single"), False, "arc_steady", moving=True),
    "pinned-persp": Case(procedural("pinned"), False, "arc_steady", pinned=True, modes=("stretch", "rigid")),
    "zigzag-sparse": Case(procedural("zigzag"), False, "arc_steady", moving=True, keys="sparse"),
}


@dataclasses.dataclass
class Scene:
    scene: object
    arm: object
    cam: object
    gp: object
    line: dict
    ancestor_index: int
    stroke_ws: np.ndarray      # float32 as stored, as float64
    stroke_u: np.ndarray       # the stroke's parameter u for the case's timing
    approx_line_as: np.ndarray  # rest line (gaps ignored) for fitting camera and stroke


def stroke_parameter(points_ws, delta_time, timing):
    if timing == "arc":
        return R.arc_length_parameter(points_ws)
    import spacetime_sketch_native as native
    return np.asarray(native.clean_timing(points_ws, delta_time if timing == "pen" else None)[0], np.float64)


def build_case(name):
    case = CASES[name]
    scene = U.new_scene()
    scene.frame_start, scene.frame_end = SCENE_FRAMES
    arm, line = case.build()
    bones = arm.data.bones
    chain, a = R.line_bones(bones, line["root"], line["tip"])
    approx_as = R.gapless_rest_joints_as(bones, chain, a)
    line_ws = R.rest_line_ws(arm, approx_as)
    cam = R.add_fitted_camera(line_ws, R.view_direction(line_ws, case.hint), case.orthographic,
                              moving=case.moving, frames=SCENE_FRAMES)
    shape, delta_time = R.stroke_shape(case.stroke)
    points = R.fitted_stroke_ws(cam, line_ws, shape, tilt=case.tilt).astype(np.float32)
    gp = U.add_stroke("Stroke", points, delta_time)
    stroke_ws = points.astype(np.float64)
    return Scene(scene, arm, cam, gp, line, a, stroke_ws, stroke_parameter(stroke_ws, delta_time, case.timing),
                 approx_as)


# --- Checks that run before the interface lands --------------------------------------------------------

@pytest.mark.parametrize("line", sorted(R.METARIG_LINES))
def test_metarig_line_is_as_shipped(line):
    """Each metarig is added by Rigify's operator; the chosen line's bones exist and hang as noted."""
    spec = R.METARIG_LINES[line]
    U.new_scene()
    obj = R.add_metarig(spec["rig"])
    assert obj.type == 'ARMATURE' and obj.mode == 'OBJECT'
    bones = obj.data.bones
    missing = [n for n in spec["chain"] if n not in bones]
    assert not missing, missing
    for name, (parent, connect, placement) in spec["tree"].items():
        bone = bones[name]
        assert (bone.parent.name if bone.parent else None, bone.use_connect) == (parent, connect), name
        assert R.head_placement(bone, 1e-4) == placement, name
        assert bone.use_inherit_rotation and bone.inherit_scale == 'FULL', name
        assert obj.pose.bones[name].rotation_mode == 'QUATERNION', name
    chain, a = R.line_bones(bones, spec["root"], spec["tip"])
    assert chain == spec["chain"] and chain[a] == spec["ancestor"]
    gaps = R.line_gaps(bones, chain, a)
    size = R.polyline_length(R.gapless_rest_joints_as(bones, chain, a))
    if spec["gapless"]:
        assert gaps.max() < 1e-6 * size, gaps
    else:
        assert gaps.max() > 1e-2 * size, gaps
    assert min(bones[n].length for n in chain) > 1e-3 * size
    # The tail side points away from the line's direction (towards the root's end).
    joints = R.gapless_rest_joints_as(bones, chain, a)
    for k, name in enumerate(chain):
        along = joints[k + 1] - joints[k]
        axis = np.array(bones[name].tail_local - bones[name].head_local)
        assert np.sign(along @ axis) == (-1 if k < a else 1), name


@pytest.mark.parametrize("name", sorted(PROCEDURAL_BUILDERS))
def test_procedural_rig_is_as_built(name):
    U.new_scene()
    obj = PROCEDURAL_BUILDERS[name]()
    bones = obj.data.bones
    line = PROCEDURAL_LINES[name]
    chain, a = R.line_bones(bones, line["root"], line["tip"])
    assert chain == line["chain"] and chain[a] == line["ancestor"]
    m = np.array(obj.matrix_world)
    norms = np.linalg.norm(m[:3, :3], axis=0)
    if name == "zigzag":
        np.testing.assert_allclose(norms, (1.0, 1.6, 0.7), rtol=1e-6)  # non-uniform, kept through the parent
        assert obj.parent is not None and obj.parent.type == 'EMPTY' and any(obj.parent.rotation_euler)
        rolls = [bpy.types.Bone.AxisRollFromMatrix(bones[n].matrix_local.to_3x3())[1] for n in chain]
        np.testing.assert_allclose(rolls, [0.0, 0.7, -1.2, 2.5, 3.1], atol=1e-5)
    if name == "inherit":
        np.testing.assert_allclose(norms, 1.3, rtol=1e-6)
        assert not bones["b2"].use_inherit_rotation and bones["b2"].use_connect
        assert bones["b3"].inherit_scale == 'ALIGNED' and not bones["b3"].use_connect
        assert R.head_placement(bones["b3"], 1e-4) == "gap"
        assert bones["b4"].inherit_scale == 'AVERAGE'
        assert R.line_gaps(bones, chain, a).max() > 0.1
    if name == "single":
        assert len(chain) == 1 and bones["b0"].parent is None
    if name == "pinned":
        assert bones["c0"].use_connect and bones["c0"].parent.name == "base"
        index, arrays = R.pose_arrays(obj)
        base_tail, c0_head = arrays["tail"][index["base"]], arrays["head"][index["c0"]]
        np.testing.assert_allclose(c0_head, base_tail, atol=1e-6)  # Blender keeps a connected head there
        assert np.linalg.norm(base_tail - np.array(bones["base"].tail_local)) > 0.3  # base is posed


def test_measurements_agree_with_blender():
    """Bulk reads equal per-bone reads; the view-plane projection agrees with Blender's own
    world_to_camera_view up to its per-axis scale and offset; rays map to their target."""
    for orthographic in (False, True):
        s = build_case("shark-persp") if not orthographic else build_case("shark-ortho-arc")
        scene = s.scene
        pb = s.arm.pose.bones["spine.005"]
        pb.rotation_quaternion = Quaternion((0.3, 0.5, 0.1), 0.7)
        pb.scale = (1.2, 0.8, 1.1)
        bpy.context.view_layer.update()
        index, arrays = R.pose_arrays(s.arm)
        i = index["spine.005"]
        np.testing.assert_allclose(arrays["matrix"][i], np.array(pb.matrix), atol=1e-6)
        np.testing.assert_allclose(arrays["head"][i], pb.head, atol=1e-6)
        np.testing.assert_allclose(arrays["tail"][i], pb.tail, atol=1e-6)
        np.testing.assert_allclose(arrays["rotation_quaternion"][i], pb.rotation_quaternion, atol=1e-7)
        cam_m = R.camera_matrix(s.cam)
        vp = R.to_view_plane(cam_m, s.stroke_ws, orthographic)
        frame = U.to_pixels(scene, s.cam, s.stroke_ws)
        for k in range(2):  # frame coordinates are an affine function of the view plane, per axis
            fit = np.polyfit(vp[:, k], frame[:, k], 1)
            np.testing.assert_allclose(np.polyval(fit, vp[:, k]), frame[:, k], atol=1e-6 * np.ptp(frame[:, k]))
        for target in vp[::10]:
            o, d = R.view_ray_ws(cam_m, target, orthographic)
            on_ray = o + np.array([[0.5], [3.0], [7.0]]) * d
            np.testing.assert_allclose(R.to_view_plane(cam_m, on_ray, orthographic), np.tile(target, (3, 1)),
                                       atol=1e-9)
        dist, u = R.locate_on_polyline(vp, s.stroke_u, vp[3:4] * 0.5 + vp[4:5] * 0.5)
        assert dist[0] < 1e-12 and abs(u[0] - 0.5 * (s.stroke_u[3] + s.stroke_u[4])) < 1e-12


@pytest.mark.parametrize("name", sorted(CASES))
def test_scene_is_fit_for_baking(name):
    """Each case's scene: stroke and rig in front of the camera at every frame, the projected rest
    line a fair part of the projected stroke, no bone seen end-on, the camera moving or not as said,
    the stroke out of the view plane as said."""
    case, s = CASES[name], build_case(name)
    frames = range(BAKE_FRAMES[0], BAKE_FRAMES[1] + 1)
    cams = []
    line_ws = R.rest_line_ws(s.arm, s.approx_line_as)
    length_ws = R.polyline_length(line_ws)
    for f in frames:
        s.scene.frame_set(f)
        m = R.camera_matrix(s.cam)
        cams.append(m)
        inv = np.linalg.inv(m)
        for pts in (s.stroke_ws, line_ws):
            depth = -(pts @ inv[:3, :3].T + inv[:3, 3])[:, 2]
            assert depth.min() > 0.5 * length_ws, (f, depth.min())
        if f == frames[0]:
            stroke_vp = R.to_view_plane(m, s.stroke_ws, case.orthographic)
            line_vp = R.to_view_plane(m, line_ws, case.orthographic)
            b = R.polyline_length(line_vp) / R.polyline_length(stroke_vp)
            assert 0.05 < b < 0.6, b
            seg_vp = np.linalg.norm(np.diff(line_vp, axis=0), axis=1)
            seg_ws = np.linalg.norm(np.diff(line_ws, axis=0), axis=1)
            scale_vp = R.polyline_length(line_vp) / length_ws
            assert (seg_vp > 0.3 * scale_vp * seg_ws).all(), seg_vp / (scale_vp * seg_ws)
    s.scene.frame_set(SCENE_FRAMES[0])  # where the stroke was laid out
    inv = np.linalg.inv(R.camera_matrix(s.cam))
    depth = -(s.stroke_ws @ inv[:3, :3].T + inv[:3, 3])[:, 2]
    assert (np.ptp(depth) > 0.2 * length_ws) == (case.tilt > 0), np.ptp(depth)
    moved = np.abs(cams[-1] - cams[0]).max()
    assert (moved > 1e-3) == case.moving, moved
    chain, _ = R.line_bones(s.arm.data.bones, s.line["root"], s.line["tip"])
    assert chain == s.line["chain"]


# --- The bake and Blender's evaluation of it -------------------------------------------------------

BAKED_CHANNELS = (".rotation_quaternion", ".scale", ".location")


def add_keys_to_keep(s):
    """Keys the bake must keep: a bystander bone's, a custom property of a line bone, the tip's
    rotation and scale outside the range. Returns the bystander's name."""
    arm, chain = s.arm, s.line["chain"]
    bpy.context.view_layer.objects.active = arm
    bpy.ops.object.mode_set(mode='POSE')
    bpy.ops.object.mode_set(mode='OBJECT')
    other = R.bystander(arm.data.bones, chain)
    pb = arm.pose.bones[other]
    pb.rotation_mode = 'QUATERNION'
    for frame, location, angle in ((3, (0.01, 0.02, -0.01), 0.1), (20, (-0.02, 0.0, 0.03), -0.2),
                                   (46, (0, 0.01, 0), 0.05)):
        pb.location, pb.rotation_quaternion = location, Quaternion((1, 0, 0), angle)
        pb.keyframe_insert("location", frame=frame)
        pb.keyframe_insert("rotation_quaternion", frame=frame)
    tip = arm.pose.bones[chain[-1]]
    for frame, angle in ((BAKE_FRAMES[0] - 3, 0.3), (BAKE_FRAMES[1] + 5, -0.2)):
        tip.rotation_quaternion, tip.scale = Quaternion((0, 0, 1), angle), (1.1, 0.9, 1.0)
        tip.keyframe_insert("rotation_quaternion", frame=frame)
        tip.keyframe_insert("scale", frame=frame)
    first = arm.pose.bones[chain[0]]
    for frame, value in ((10, 1.0), (30, 2.0)):
        first["sts_marker"] = value
        first.keyframe_insert('["sts_marker"]', frame=frame)
    return other


def request_for(s, case, mode):
    extra = {"tolerance": TOLERANCE} if case.keys == "sparse" else {}
    return dict(stroke=s.gp.name, armature=s.arm.name, from_bone=s.line["root"], to_bone=s.line["tip"],
                camera=s.cam.name, frames=BAKE_FRAMES, timing=case.timing, behavior="path",
                joints=case.joints, bone_stretch=mode, inherit_stretch=case.inherit_stretch,
                keys=case.keys, **extra)


def run_bake(s, case, mode):
    s.scene.frame_set(BAKE_FRAMES[0])
    return U.bake(**request_for(s, case, mode))


def settings(arm, chain):
    return {n: (arm.data.bones[n].use_inherit_rotation, arm.data.bones[n].inherit_scale) for n in chain}


def check_keys(pre, post, chain, frames, dense, key_frames=0):
    chain_set = set(chain)
    for key, old in pre.items():
        assert key in post, key
        new = post[key]
        bone = R.bone_of(key[0])
        if bone in chain_set and key[0].endswith(BAKED_CHANNELS):
            # A channel the bake writes: its keys outside the range keep their place and settings
            # (their automatic handles may follow their new neighbours).
            out_old = (old["co"][:, 0] < frames[0]) | (old["co"][:, 0] > frames[1])
            out_new = (new["co"][:, 0] < frames[0]) | (new["co"][:, 0] > frames[1])
            assert out_old.sum() == out_new.sum() > 0, key
            for prop in ("co",) + R.KEY_ENUMS:
                assert new[prop][out_new].tobytes() == old[prop][out_old].tobytes(), (key, prop)
        else:
            for prop in R.KEY_FLOATS + R.KEY_ENUMS + ("group",):
                same = new[prop] == old[prop] if prop == "group" else new[prop].tobytes() == old[prop].tobytes()
                assert same, (key, prop)
    for key in post.keys() - pre.keys():
        bone = R.bone_of(key[0])
        assert bone in chain_set and key[0].endswith(BAKED_CHANNELS), key
        assert post[key]["group"] == bone, key
    frame_count = frames[1] - frames[0] + 1
    for bone in chain:
        for prop, width in (("rotation_quaternion", 4), ("scale", 3)):
            for k in range(width):
                co = post[(f'pose.bones["{bone}"].{prop}', k)]["co"]
                inside = co[(co[:, 0] >= frames[0]) & (co[:, 0] <= frames[1]), 0]
                if dense:
                    np.testing.assert_array_equal(inside, np.arange(frames[0], frames[1] + 1))
                    continue
                # Sparse: the line's key frames, ALIGNED Bezier handles; a channel that stays flat
                # over the range (a bone's side scales in stretch mode): its two ends, LINEAR.
                key = post[(f'pose.bones["{bone}"].{prop}', k)]
                at = (co[:, 0] >= frames[0]) & (co[:, 0] <= frames[1])
                values = co[at, 1]
                if len(inside) == 2 and values[0] == values[1]:
                    assert inside.tolist() == [frames[0], frames[1]], (bone, prop, k)
                    assert (key["interpolation"][at] == R.enum_value("interpolation", "LINEAR")).all()
                else:
                    assert len(inside) == key_frames < frame_count, (bone, prop, k, len(inside))
                    assert (key["handle_left_type"][at] == R.enum_value("handle_left_type", "ALIGNED")).all()


def same_keys(a, b):
    assert a.keys() == b.keys()
    for key in a:
        for prop in R.KEY_FLOATS + R.KEY_ENUMS:
            assert a[key][prop].tobytes() == b[key][prop].tobytes(), (key, prop)


def outward_parent(j, a):
    """The joint from which joint j is reached in a solve going outward from the ancestor, whose
    ends are joints a and a + 1."""
    return j + 1 if j < a else j - 1


def project_joints(ev, joints_as, orthographic):
    m, c = ev["world_from_armature"], ev["world_from_camera"]
    out = np.empty(joints_as.shape[:2] + (2,))
    for f in range(len(joints_as)):
        ws = joints_as[f] @ m[f][:3, :3].T + m[f][:3, 3]
        out[f] = R.to_view_plane(c[f], ws, orthographic)
    return out


def distance_to_ray_as(ev, f, point_as, target_vp, orthographic):
    o_ws, d_ws = R.view_ray_ws(ev["world_from_camera"][f], target_vp, orthographic)
    inv = np.linalg.inv(ev["world_from_armature"][f])
    o_as, d_as = inv[:3, :3] @ o_ws + inv[:3, 3], inv[:3, :3] @ d_ws
    d_as /= np.linalg.norm(d_as)
    return np.linalg.norm(np.cross(point_as - o_as, d_as))


@pytest.mark.parametrize("name,mode", [(n, m) for n in sorted(CASES) for m in CASES[n].modes])
def test_blender_evaluation_matches_the_solved_line(name, mode):
    case, s = CASES[name], build_case(name)
    arm, chain, a = s.arm, s.line["chain"], s.ancestor_index
    bones = arm.data.bones
    add_keys_to_keep(s)
    before_settings = settings(arm, chain)
    pre = R.key_snapshot(arm)
    summary = run_bake(s, case, mode)
    post = R.key_snapshot(arm)
    again = run_bake(s, case, mode)
    same_keys(post, R.key_snapshot(arm))  # a second bake: identical, bit for bit
    np.testing.assert_array_equal(np.asarray(again.joints_as), np.asarray(summary.joints_as))

    frames = np.arange(BAKE_FRAMES[0], BAKE_FRAMES[1] + 1)
    F, J = len(frames), len(chain) + 1
    # The line as the summary names it.
    assert list(summary.chain) == chain and summary.bone_stretch == mode
    joint_bones = [tuple(jb) for jb in summary.joint_bones]
    assert len(joint_bones) == J and all(b in chain and end in ("head", "tail") for b, end in joint_bones)
    assert joint_bones[0] == (chain[0], "head" if a == 0 else "tail") and joint_bones[-1] == (chain[-1], "tail")
    rest_as = R.bone_end_as(bones, joint_bones)
    size = R.polyline_length(rest_as)
    if s.line["gapless"]:
        np.testing.assert_allclose(rest_as, R.gapless_rest_joints_as(bones, chain, a), atol=1e-6 * size)
    joints_as = np.asarray(summary.joints_as, dtype=np.float64)
    targets_vp = np.asarray(summary.targets_vp, dtype=np.float64)
    assert joints_as.shape == (F, J, 3) and targets_vp.shape == (F, J, 2)

    ev = R.evaluate_frames(s.scene, arm, s.cam, frames)
    idx = ev["index"]
    got_as = R.joints_from(ev, joint_bones)
    got_vp = project_joints(ev, got_as, case.orthographic)
    line_length_vp = np.array([R.polyline_length(t) for t in targets_vp])
    first = 1 if case.pinned else 0  # a pinned root's head stays where its parent holds it

    if case.keys == "every-frame":
        error = np.linalg.norm(got_as - joints_as, axis=2).max()
        assert error <= 1e-5 * size, error / size

    # The targets: on the line followed (the C1 curve through the stroke's samples, corners where
    # the first view sees them) as each frame's camera sees it, at u = (1 - b) t + b s_i.
    import spacetime_sketch_native as native
    rest_ws0 = rest_as @ ev["world_from_armature"][0][:3, :3].T + ev["world_from_armature"][0][:3, 3]
    stroke_vp0 = R.to_view_plane(ev["world_from_camera"][0], s.stroke_ws, case.orthographic)
    # (The bake's corners: a cusp found between two samples may land on either of them when the
    # stroke is read back from the file in float32.)
    corners = list(summary.line_corners)
    line_vp0 = native.followed_line(stroke_vp0, s.stroke_u, corners)[0]
    # The bake's line is that curve (its pieces may differ where the stroke's float32 copy in the
    # file tips a subdivision), and it stays on the stroke.
    bake_line = np.asarray(summary.line_vp)
    assert R.locate_on_polyline(line_vp0, np.linspace(0, 1, len(line_vp0)), bake_line)[0].max() <= \
        1e-5 * R.polyline_length(line_vp0)
    off = R.locate_on_polyline(stroke_vp0, s.stroke_u, line_vp0)[0]
    assert off.max() <= 2e-3 * R.polyline_length(stroke_vp0), off.max() / R.polyline_length(stroke_vp0)
    b_expected = R.polyline_length(R.to_view_plane(ev["world_from_camera"][0], rest_ws0, case.orthographic)) / \
        R.polyline_length(bake_line)
    if not case.pinned:
        assert abs(summary.body_ratio - b_expected) <= 1e-6 * b_expected, (summary.body_ratio, b_expected)
    b = summary.body_ratio
    s_joint = np.linspace(0, 1, J) if case.joints == "even" else \
        np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(rest_as, axis=0), axis=1))]) / size
    for f in range(F):
        stroke_vp = R.to_view_plane(ev["world_from_camera"][f], s.stroke_ws, case.orthographic)
        line_vp, line_u, _ = native.followed_line(stroke_vp, s.stroke_u, corners)
        dist, u = R.locate_on_polyline(line_vp, line_u, targets_vp[f, first:])
        assert dist.max() <= 1e-6 * R.polyline_length(line_vp), (f, dist.max())
        if mode != "rigid" and not case.pinned:
            t = f / (F - 1)
            np.testing.assert_allclose(u, (1 - b) * t + b * s_joint, atol=1e-6, err_msg=f"frame {frames[f]}")

    # On the line: stretch and volume everywhere; sparse keys within their tolerance.
    error_vp = np.linalg.norm(got_vp - targets_vp, axis=2)[:, first:].max(axis=1) / line_length_vp
    if mode != "rigid":
        limit = 2 * TOLERANCE if case.keys == "sparse" else 1e-3
        assert error_vp.max() <= limit, (error_vp.argmax() + frames[0], error_vp.max())
    if case.pinned:
        base_tail = ev["tail"][:, idx[bones[chain[0]].parent.name]]
        np.testing.assert_allclose(got_as[:, 0], base_tail, atol=1e-5 * size)
        np.testing.assert_allclose(got_as[:, 0], np.repeat(got_as[:1, 0], F, axis=0), atol=1e-5 * size)

    # Scales of the bones from Blender's evaluated matrices (armature space): the lengths of their
    # x, y, z columns over those of the rest matrices (a bone's evaluated length is its y column's
    # length times Bone.length). 1e-6 beyond what Blender's own float rest matrix allows (rest_off).
    chain_idx = [idx[n] for n in chain]
    all_axes = np.linalg.norm(ev["matrix"][:, :, :3, :3], axis=2) / ev["rest_axes"]  # (F, bones, 3)
    all_tol = 1e-6 + 2 * ev["rest_off"][None, :, None]
    axes, axes_tol = all_axes[:, chain_idx], all_tol[:, chain_idx]
    channel = ev["scale"][:, chain_idx]
    if mode == "rigid":
        excess = np.abs(all_axes - 1) - all_tol  # every bone of the rig keeps its length
        assert excess.max() <= 0, (np.unravel_index(excess.argmax(), excess.shape), excess.max())
        seg_rest = np.linalg.norm(np.diff(rest_as, axis=0), axis=1)
        seg_got = np.linalg.norm(np.diff(got_as, axis=1), axis=2)
        assert np.abs(seg_got - seg_rest).max() <= 1e-5 * size
        checked = 0
        for f in range(F):
            tol = 1e-3 * line_length_vp[f]
            err = np.linalg.norm(got_vp[f] - targets_vp[f], axis=1)
            if case.pinned:
                reached_from = {1: 0}
            else:
                placed = a if err[a] <= err[a + 1] else a + 1
                assert err[placed] <= tol, (frames[f], placed, err[placed] / line_length_vp[f])
                reached_from = {a + 1 if placed == a else a: placed}
            reached_from.update({j: outward_parent(j, a) for j in range(J) if j not in (a, a + 1)})
            for j, p in reached_from.items():
                reach = np.linalg.norm(rest_as[j] - rest_as[p])
                if distance_to_ray_as(ev, f, got_as[f, p], targets_vp[f, j], case.orthographic) <= (1 - 1e-3) * reach:
                    assert err[j] <= tol, (frames[f], j, err[j] / line_length_vp[f])
                    checked += 1
        assert checked > 0
    if mode == "stretch" and not case.inherit_stretch:
        assert (np.abs(axes[:, :, [0, 2]] - 1) <= axes_tol).all()  # the stretch is along the bone only
    if mode == "volume":
        np.testing.assert_allclose(channel[:, :, [0, 2]], np.repeat(1 / np.sqrt(channel[:, :, 1:2]), 2, axis=2),
                                   rtol=1e-6)
        assert (np.abs(axes[:, :, [0, 2]] * np.sqrt(axes[:, :, 1:2]) - 1) <= 2 * axes_tol).all()
    if mode == "stretch" and case.orthographic and not case.inherit_stretch:
        # The swing turns about the view direction: each bone's depth is its stretch times its rest
        # depth. With non-uniform object scale the turn is about the view's image in armature space.
        # (With inherited stretch a child's parent space is itself stretched: a turn there is not a
        # turn in the world, and only the landing on the line holds.)
        v_rest = np.array([bones[n].tail_local - bones[n].head_local for n in chain], dtype=np.float64)
        for f in range(F):
            m = ev["world_from_armature"][f][:3, :3]
            d_ws = -ev["world_from_camera"][f][:3, 2]
            v = ev["tail"][f, chain_idx] - ev["head"][f, chain_idx]
            stretch = np.linalg.norm(v, axis=1) / np.linalg.norm(v_rest, axis=1)
            if case.depth_rule == "world":
                depth, rest_depth, tol = v @ m.T @ d_ws, v_rest @ m.T @ d_ws, 1e-5 * R.polyline_length(rest_ws0)
            else:
                u_as = np.linalg.solve(m, d_ws)
                u_as /= np.linalg.norm(u_as)
                depth, rest_depth, tol = v @ u_as, v_rest @ u_as, 1e-5 * size
            np.testing.assert_allclose(depth, stretch * rest_depth, atol=tol, err_msg=f"frame {frames[f]}")

    # Quaternions continuous from frame to frame.
    q = ev["rotation_quaternion"][:, chain_idx]
    assert (np.sum(q[1:] * q[:-1], axis=2) >= 0).all()
    # Settings: inherit rotation as the user set it; inherit scale too when the stretch is inherited.
    after_settings = settings(arm, chain)
    for n in chain:
        assert after_settings[n][0] == before_settings[n][0], n
        if case.inherit_stretch:
            assert after_settings[n] == before_settings[n], n
    check_keys(pre, post, chain, BAKE_FRAMES, case.keys == "every-frame", summary.key_frames)
    if case.keys == "sparse" and mode == "stretch" and not case.inherit_stretch:
        # The side scales stay 1 in stretch mode: flat channels, two keys each.
        for bone in chain:
            for k in (0, 2):
                co = post[(f'pose.bones["{bone}"].scale', k)]["co"]
                assert ((co[:, 0] >= BAKE_FRAMES[0]) & (co[:, 0] <= BAKE_FRAMES[1])).sum() == 2, (bone, k)

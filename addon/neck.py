# SPDX-License-Identifier: GPL-3.0-or-later
"""Rigify's neck and head (spines.super_head: the Human's, Wolf's, Cat's, Bird's, Shark's), solved
on the visible line and set on its controls through Blender's own evaluation of the rig (issue 12,
point 3).

The visible line (`ORG-spine.004 -> .005 -> .006` on the Human, or their DEF- twins: the neck's
bones, then the head) has joints J_0 .. J_n. The rig places them through mechanism bones:

    J_0      the neck's base: carried by the body (the neck control's head; held)
    J_k      (0 < k < n - 1) a middle joint of the neck: the head of a tweak control (tweak_spine.005)
             riding on `MCH-STR-neck`, which Stretches To the head, at Copy Rotation of half the head's
    J_(n-1)  the head's joint: the neck control's tail (the neck stretches along its y axis)
    J_n      the head's tip: the head control spans the last bone

and the controls hang from `MCH-ROT-neck` and `MCH-ROT-head`, which follow torso's rotation at a
driven influence (Rigify's neck_follow and head_follow): a partial Copy Rotation is a blend of two
rotations that this add-on does not write again in closed form. So the line is solved by the core
as a plain chain held at its base (the virtual chain of the visible bones), then, frame by frame:
the neck is turned so its tail lands on J_(n-1) (and stretched to reach it), the rig evaluated, the
head posed on the last bone, the rig evaluated, each middle tweak moved onto its joint (location
only), the rig evaluated again; the visible joints Blender then gives are checked against the
solve (PROBE_TOLERANCE of the line's length; a corrective pass is run when they are off, and the
bake refused if they stay off). Keyed: the neck and the head (rotation, scale), the middle tweaks
(location). About 4 evaluations of the rig per frame: 250 frames of a generated Human take a few
seconds.

Coordinate spaces: *_as armature space (Bone.matrix_local, PoseBone.matrix); a bone's "basis" is
its own channels (matrix_basis).
"""

from dataclasses import dataclass

import numpy as np

from . import rig_safety
from .controls import _ancestors
from .errors import BakeError
from .rotations import basis_channels, chain_rotations, fit_channels, make_continuous, quat_matrices

JOINT_TOLERANCE = 1e-3  # relative to the line's rest length: joints that are "the same"
PROBE_TOLERANCE = 1e-3  # relative to the line's rest length: Blender's evaluation agrees with the solve
PASSES = 3              # corrective passes at most per frame


@dataclass
class NeckLine:
    visible: list               # the visible bones (as named: ORG- or DEF-), base to head: the virtual chain
    neck: str                   # the control whose head is J_0 and tail J_(n-1)
    middles: list               # the tweak controls at J_1 .. J_(n-2)
    head: str                   # the control spanning the last visible bone
    asked: list                 # the line as named
    size: float                 # the visible line's rest length
    rest_seg_as: np.ndarray     # (n, 4, 4) the visible bones' rest matrices
    arm: object = None          # the armature object, and the scene stepped through the frames
    scene: object = None
    frames: tuple = (1, 1)
    parent_pose_as: np.ndarray = None  # the virtual chain's root parent: pose (4 x 4 or F x 4 x 4), rest
    parent_rest_as: np.ndarray = None

    @property
    def controls(self):
        return [self.neck] + list(self.middles) + [self.head]

    @property
    def anchor(self):
        return self.neck

    @property
    def channels(self):
        """Per keyed control, the channels a bake keys."""
        return [("rotation", "scale")] + [("location",)] * len(self.middles) + [("rotation", "scale")]

    def segment_rotations(self, result):
        """(F, n, 3, 3) the solved visible bones' rotations in armature space (the core's local
        rotations carried down the virtual chain from its root's parent; about right only under a
        parent that scales unevenly, where the neck and head are swung onto the solved joints)."""
        local_r = quat_matrices(np.asarray(result["rotation"], dtype=np.float64))
        parent = np.broadcast_to(np.asarray(self.parent_pose_as, dtype=np.float64), (len(local_r), 4, 4))
        carried = parent[:, :3, :3] @ np.linalg.inv(np.asarray(self.parent_rest_as, dtype=np.float64)[:3, :3])
        carried = carried / np.linalg.norm(carried, axis=1, keepdims=True)  # (its scale aside)
        return chain_rotations(local_r, self.rest_seg_as[:, :3, :3], carried)

    def targets(self, result):
        """Per frame, the armature-space pose the neck and the head are set to (F, 4, 4 each) and
        the joints (F, n + 1, 3), from the core's solve of the virtual chain."""
        joints_as = np.asarray(result["joints_as"], dtype=np.float64)
        n = len(self.visible)
        expected = [(k, "head") for k in range(n)] + [(n - 1, "tail")]
        if "joint_bones" in result and [tuple(j) for j in result["joint_bones"]] != expected:
            raise BakeError(f"the solve of {self.visible[0]}..{self.visible[-1]} gave its joints in an unexpected "
                            f"order ({result['joint_bones']}): the bake has no form for its controls")
        seg_r = self.segment_rotations(result)
        seg_scale = np.asarray(result["scale"], dtype=np.float64)
        bones = self.arm.data.bones
        rest_r = self.rest_seg_as[:, :3, :3]
        frames = len(joints_as)
        # The neck: carried with the first visible bone, then swung so its y axis reaches the head's joint.
        neck_rest = np.array(bones[self.neck].matrix_local, dtype=np.float64)
        reach = joints_as[:, n - 1] - joints_as[:, 0]
        length = np.linalg.norm(reach, axis=1)
        along = reach / length[:, None]
        neck_r = seg_r[:, 0] @ (rest_r[0].T @ neck_rest[:3, :3])
        neck_r = _swing(neck_r[:, :, 1], along) @ neck_r
        neck_as = np.repeat(np.eye(4)[None], frames, axis=0)
        neck_as[:, :3, :3] = neck_r * np.stack([np.ones(frames), length / bones[self.neck].length,
                                                np.ones(frames)], axis=1)[:, None, :]
        neck_as[:, :3, 3] = joints_as[:, 0]
        # The head: the last visible bone's pose (its scale the solve's, when the bones stretch).
        head_rest = np.array(bones[self.head].matrix_local, dtype=np.float64)
        head_as = np.repeat(np.eye(4)[None], frames, axis=0)
        head_r = seg_r[:, n - 1] @ (rest_r[n - 1].T @ head_rest[:3, :3])
        tip = joints_as[:, n] - joints_as[:, n - 1]  # (its y axis exactly on the solved last segment)
        head_r = _swing(head_r[:, :, 1], tip / np.linalg.norm(tip, axis=1, keepdims=True)) @ head_r
        head_as[:, :3, :3] = head_r * seg_scale[:, n - 1][:, None, :]
        head_as[:, :3, 3] = joints_as[:, n - 1]
        return neck_as, head_as, joints_as

    def convert(self, result):
        """The core's result on the virtual chain as the controls' own channels, set frame by frame
        through Blender's evaluation of the rig: a copy of the result whose channels (F, m, 10) and
        views are the keyed controls'. Raises BakeError when the rig does not put the visible
        joints on the solve's."""
        from mathutils import Matrix

        neck_as, head_as, joints_as = self.targets(result)
        arm, scene = self.arm, self.scene
        pose = arm.pose.bones
        controls = self.controls
        saved = [(pose[c], tuple(pose[c].location), tuple(pose[c].rotation_quaternion), tuple(pose[c].rotation_euler),
                  tuple(pose[c].rotation_axis_angle), tuple(pose[c].scale)) for c in controls]
        current = scene.frame_current, scene.frame_subframe
        view_layer = _view_layer(scene)
        frames = range(self.frames[0], self.frames[1] + 1)
        out = np.zeros((len(frames), len(controls), 10))
        tolerance = PROBE_TOLERANCE * self.size

        def basis_of(name, pose_as):
            """A control's basis (4 x 4) giving it the armature-space pose pose_as, its parent as evaluated now."""
            m = arm.convert_space(pose_bone=pose[name], matrix=Matrix(pose_as.tolist()), from_space='POSE',
                                  to_space='LOCAL')
            return np.array(m, dtype=np.float64)

        def turn(name, pose_as):  # rotation and scale; its location left as the rig has it
            channels = basis_channels(basis_of(name, pose_as)[None])[0]
            pb = pose[name]
            pb.rotation_quaternion = channels[:4]
            pb.scale = channels[4:7]
            return channels

        try:
            for i, frame in enumerate(frames):
                scene.frame_set(frame)
                for _ in range(PASSES):
                    neck = turn(self.neck, neck_as[i])
                    view_layer.update()
                    head = turn(self.head, head_as[i])
                    view_layer.update()
                    middles = []
                    for k, name in enumerate(self.middles, start=1):
                        at = np.array(pose[name].matrix, dtype=np.float64)
                        at[:3, 3] = joints_as[i, k]
                        channels = basis_channels(basis_of(name, at)[None])[0]
                        pose[name].location = channels[7:]
                        channels[:4] = np.array(pose[name].matrix_basis.to_quaternion())
                        middles.append(channels)
                    view_layer.update()
                    got = np.array([pose[b].head for b in self.visible] + [pose[self.visible[-1]].tail])
                    off = np.linalg.norm(got - joints_as[i], axis=1)
                    if off.max() <= tolerance:
                        break
                else:
                    k = int(np.argmax(off))
                    bone, end = (self.visible[k], "head") if k < len(self.visible) else (self.visible[-1], "tail")
                    raise BakeError(f"at frame {frame}, Blender's evaluation of the rig puts the {end} of {bone!r} "
                                    f"{off[k] / self.size:.1%} of the line's length away from the solved line, with "
                                    f"its controls {', '.join(controls)} set on it: the rig moves it otherwise "
                                    "(a constraint or driver this bake does not know)")
                neck[7:] = np.array(pose[self.neck].location)
                head[7:] = np.array(pose[self.head].location)
                out[i] = [neck] + middles + [head]
        finally:
            for pb, loc, quat, euler, axis_angle, scale in saved:
                pb.location, pb.rotation_quaternion, pb.rotation_euler = loc, quat, euler
                pb.rotation_axis_angle, pb.scale = axis_angle, scale
            scene.frame_set(current[0], subframe=current[1])
        make_continuous(out[:, :, :4])
        converted = dict(result)
        converted["channels"] = out
        converted["rotation"], converted["scale"], converted["location"] = out[..., :4], out[..., 4:7], out[..., 7:]
        converted.pop("sparse", None)
        return converted

    def sparse(self, converted, tolerance, forced=()):
        """Sparse keys of the controls' channels (converted: convert()'s): fit_channels'."""
        return fit_channels(converted["channels"], tolerance, forced, self.size)


def _view_layer(scene):
    import bpy
    layer = bpy.context.view_layer
    return layer if layer is not None and bpy.context.scene == scene else scene.view_layers[0]


def _swing(a, b):
    """(F, 3, 3) the least rotations taking unit vectors a (F, 3) onto unit vectors b (F, 3)."""
    a = a / np.linalg.norm(a, axis=1, keepdims=True)
    v = np.cross(a, b)
    c = np.einsum("fi,fi->f", a, b)
    k = np.zeros((len(a), 3, 3))
    k[:, 0, 1], k[:, 0, 2], k[:, 1, 2] = -v[:, 2], v[:, 1], -v[:, 0]
    k[:, 1, 0], k[:, 2, 0], k[:, 2, 1] = v[:, 2], -v[:, 1], v[:, 0]
    factor = np.where(c > -1.0 + 1e-9, 1.0 / (1.0 + np.maximum(c, -1.0 + 1e-9)), 0.0)
    return np.eye(3)[None] + k + (k @ k) * factor[:, None, None]


def _copied(pose_bone, arm):
    """The bone a bone copies whole (an enabled Copy Transforms of the same armature, full influence), or None."""
    for con in pose_bone.constraints:
        if (con.type == 'COPY_TRANSFORMS' and con.enabled and con.influence >= rig_safety.FULL_INFLUENCE
                and getattr(con, "target", None) == arm and con.subtarget):
            return con.subtarget
    return None


def _carrier(arm, name):
    """The bone at the end of a bone's Copy Transforms (DEF- -> ORG- -> a control), or None when it copies none."""
    pose, seen = arm.pose.bones, [name]
    while len(seen) < 8:
        target = _copied(pose[seen[-1]], arm)
        if target is None or target not in pose or target in seen:
            break
        seen.append(target)
    return seen[-1] if len(seen) > 1 else None


def _same_point(a, b, tolerance):
    return float(np.linalg.norm(np.asarray(a, dtype=np.float64) - np.asarray(b, dtype=np.float64))) <= tolerance


def _same_bone(bones, a, b, tolerance):
    """Whether two bones have the same rest head, tail (within `tolerance`) and roll."""
    a, b = bones[a], bones[b]
    x_a, x_b = np.array(a.matrix_local)[:3, 0], np.array(b.matrix_local)[:3, 0]
    return (_same_point(a.head_local, b.head_local, tolerance) and _same_point(a.tail_local, b.tail_local, tolerance)
            and float(x_a @ x_b) >= 1.0 - 1e-6)


def _visible_line(arm, names, ends):
    """The visible bones a line named by its ends stands for: the named line itself when its last bone
    copies a control; for a line named by the neck and head controls, the chain of bones whose last
    one copies the head (an ORG- one first) up to the bone whose head is the neck's. None otherwise."""
    bones = arm.data.bones
    if _carrier(arm, names[-1]) is not None:
        return list(names)
    first, last = ends
    size = bones[first].length + bones[last].length
    copies_last = [b.name for b in bones if _carrier(arm, b.name) == last
                   and _same_bone(bones, b.name, last, JOINT_TOLERANCE * size)]
    copies_last.sort(key=lambda n: (not n.startswith("ORG-"), n))
    for name in copies_last:
        line = [name]
        while bones[line[-1]].parent is not None and not _same_point(bones[line[-1]].head_local,
                                                                     bones[first].head_local, JOINT_TOLERANCE * size):
            line.append(bones[line[-1]].parent.name)
        if _same_point(bones[line[-1]].head_local, bones[first].head_local, JOINT_TOLERANCE * size):
            line.reverse()
            if all(_carrier(arm, b) is not None for b in line):
                return line
    return None


def resolve(arm, names, allowed=(), ends=None, scene=None):
    """The NeckLine a body line is (names: the line's bones, in line order; ends: its two ends as
    named), or None when it is not a neck and head of Rigify's kind (the other rules then apply).
    Raises BakeError (one line) when it is one that cannot be baked as the rig stands."""
    bones = arm.data.bones
    ends = ends or (names[0], names[-1])
    if any(e not in bones for e in ends) or len(names) < 2:
        return None
    visible = _visible_line(arm, names, ends)
    if visible is None or len(visible) < 2:
        return None
    n = len(visible)
    joints = [np.array(bones[b].head_local, dtype=np.float64) for b in visible] + [np.array(bones[visible[-1]].tail_local)]
    size = float(sum(bones[b].length for b in visible))
    tolerance = JOINT_TOLERANCE * size
    carriers = [_carrier(arm, b) for b in visible]
    from .spine import _Rig
    r = _Rig(arm, allowed)
    head = carriers[-1]
    if not _same_bone(bones, head, visible[-1], tolerance):
        return None
    neck = next((b for b in _ancestors(bones, head) if r.touchable(b)), None)
    if neck is None or not (_same_point(bones[neck].head_local, joints[0], tolerance)
                            and _same_point(bones[neck].tail_local, joints[n - 1], tolerance)):
        return None
    base_carrier = carriers[0]
    if not (_same_point(bones[base_carrier].head_local, joints[0], tolerance)
            and neck in _ancestors(bones, base_carrier)):
        return None
    middles = carriers[1:n - 1]
    for k, name in enumerate(middles, start=1):
        if not _same_point(bones[name].head_local, joints[k], tolerance) or neck not in _ancestors(bones, name):
            return None
    line = NeckLine(visible=list(visible), neck=neck, middles=list(middles), head=head, asked=list(ends), size=size,
                    rest_seg_as=np.array([np.array(bones[b].matrix_local, dtype=np.float64) for b in visible]),
                    arm=arm, scene=scene)
    rig_safety.check_untouched(arm, line.controls, allowed)
    for name in line.controls:
        keyed_elsewhere = [c for c in arm.pose.bones[name].constraints if c.enabled and c.influence > 0.0]
        if keyed_elsewhere:
            raise BakeError(f"the neck and head {visible[0]!r}..{visible[-1]!r}: control {name!r} is moved by its "
                            f"constraint {keyed_elsewhere[0].name!r} ({keyed_elsewhere[0].type}): the bake cannot "
                            "set it")
    return line

# SPDX-License-Identifier: GPL-3.0-or-later
"""A visible chain carried segment by segment by controls that hang from one anchor: Rigify's spine
(issue 12, point 2), solved in closed form on a *virtual chain*.

Rigify's spine (spines.basic_spine) is not a chain in disguise: its FK controls hang from `torso`
in two halves (through MCH links copying half of hips'/chest's local transform), and the hips half
is inverted (spine_fk.001's head at the pivot, spine_fk's at the joint above the one it carries).
But every visible segment (DEF-spine.k, J_k -> J_k+1) is carried rigidly by one control whose head is
at one end of the segment and whose other end lies on its y axis (at plus or minus its length):

    segment k                 its control      the control's head
    DEF-spine   (J0 -> J1)    spine_fk         J1 (points up: J0 at minus its length)
    DEF-spine.001 (J1 -> J2)  spine_fk.001     J2, the pivot (points up)
    DEF-spine.002 (J2 -> J3)  spine_fk.002     J2
    DEF-spine.003 (J3 -> J4)  spine_fk.003     J3

and the controls are joined to their common anchor (torso) through links that are rigid rest
offsets while the bones those links copy (hips, chest) are at rest. So:

1. the core solves the line on a virtual chain whose rest geometry is the visible one (the DEF
   bones' rest matrices: a plain connected chain J0 -> J4, as on a metarig), giving per frame each
   segment's armature-space rotation W_k, its scale and the joints;
2. each segment's control takes W_k . O_k (O_k = Rseg_k_rest^-1 . Rc_k_rest, constant: it holds the
   180-degree flip of the hips side); its head goes on the joint it sits at; a control with no
   control below it in the line also takes the segment's stretch (its y axis is along the segment);
   the others stay unscaled (their stretch would pass to the controls below, sheared): the next
   control's location carries the stretch instead;
3. the anchor keeps its rest rotation and scale and gets the location that puts the first
   control's head on its joint;
4. each control's local channels (matrix_basis) are found top-down through its parent chain, a
   link's pose being its parent's pose . rest_parent^-1 . rest_link.

Refused in one line: a link whose constraint copies a bone that is posed or animated (hips, chest),
a link with a pose or a driver of its own, an anchor that is rotated, scaled or has rotation/scale
keys, controls that are not quaternion, and (the probe) a rig whose evaluation does not put the
visible joints where this closed form does. Sparse keys are fitted to the controls' own channels.

Coordinate spaces: *_as armature space (Bone.matrix_local, PoseBone.matrix); "local" channels are
a bone's matrix_basis (its own rest frame).
"""

from dataclasses import dataclass, field

import numpy as np

from . import compat, rig_safety
from .rotations import basis_channels, chain_rotations, fit_channels, make_continuous, quat_matrices
from .errors import BakeError

SPAN_TOLERANCE = 1e-3   # relative to the visible line's rest length: a control spans a segment
POSE_TOLERANCE = 1e-5   # identity channels
PROBE_TOLERANCE = 1e-3  # relative to the line's rest length: Blender's evaluation agrees with the closed form
LINK_COPIES = frozenset({"COPY_TRANSFORMS", "COPY_ROTATION", "COPY_LOCATION", "COPY_SCALE"})


@dataclass
class SpineLine:
    visible: list               # the visible (DEF) bones, bottom to top: the virtual chain
    segment_controls: list      # per visible segment, the control that carries it
    anchor: str                 # the controls' common ancestor (a control): location keys only
    controls: list              # the keyed controls: the anchor first, then the segments' in line order
    topdown: list               # the same, each after the control it hangs from
    asked: list                 # the line as named
    rest_seg_as: np.ndarray     # (n, 4, 4) the visible bones' rest matrices
    head_joint: list            # per segment control, the joint its head sits at (k or k + 1)
    scaled: list                # per segment control, whether it takes its segment's stretch
    paths: dict                 # {control: [links from the keyed control above, top-down]}
    above: dict                 # {control: the keyed control above it}
    rest_as: dict               # {bone: rest matrix} of every bone of the paths
    anchor_parent_as: np.ndarray  # the anchor's parent's evaluated pose . its rest^-1 (4 x 4)
    size: float
    bone_lengths: list = field(default_factory=list)  # the visible bones' rest lengths

    @property
    def channels(self):
        """Per keyed control, the channels a bake keys: the anchor its location only."""
        return [("location",)] + [("rotation", "scale", "location")] * (len(self.controls) - 1)

    def convert(self, result):
        """The core's result on the virtual chain as the controls' local channels: a copy of the
        result whose channels (F, m, 10) and views are the keyed controls'."""
        rot = np.asarray(result["rotation"], dtype=np.float64)      # (F, n, 4) w x y z, local
        seg_scale = np.asarray(result["scale"], dtype=np.float64)   # (F, n, 3)
        joints_as = np.asarray(result["joints_as"], dtype=np.float64)  # (F, n + 1, 3)
        frames, n = rot.shape[0], rot.shape[1]
        expected = [(k, "head") for k in range(n)] + [(n - 1, "tail")]
        if "joint_bones" in result and [tuple(j) for j in result["joint_bones"]] != expected:
            raise BakeError(f"the solve of {self.visible[0]}..{self.visible[-1]} gave its joints in an unexpected order "
                            f"({result['joint_bones']}): the bake has no closed form for its controls")
        rest_r = self.rest_seg_as[:, :3, :3]
        # World rotations of the virtual segments (a plain chain from its root, parent identity,
        # children inheriting rotation).
        seg_r = chain_rotations(quat_matrices(rot), rest_r)                # (F, n, 3, 3)
        order = {name: k for k, name in enumerate(self.segment_controls)}
        pose_as = {}
        # The anchor: rest rotation and scale, moved so the first control's head lands on its joint.
        first = next(c for c in self.topdown[1:] if self.above[c] == self.anchor)
        k = order[first]
        at_rest = self.anchor_parent_as @ self.rest_as[self.anchor]
        # (where the first control's head stands with the anchor at rest)
        head_rest = self._offset(np.repeat(at_rest[None], frames, 0), first)[:, :3, 3]
        anchor_pose = np.repeat(at_rest[None], frames, axis=0)
        anchor_pose[:, :3, 3] += joints_as[:, self.head_joint[k]] - head_rest
        pose_as[self.anchor] = anchor_pose
        out = np.zeros((frames, len(self.controls), 10))
        basis = np.linalg.inv(np.repeat(at_rest[None], frames, 0)) @ anchor_pose
        out[:, 0] = basis_channels(basis)
        for name in self.topdown[1:]:  # (each after the control it hangs from)
            m, k = self.controls.index(name), order[name]
            target = np.repeat(np.eye(4)[None], frames, axis=0)
            offset_r = rest_r[k].T @ self.rest_as[name][:3, :3]
            linear = seg_r[:, k] @ offset_r
            if self.scaled[k]:
                s = seg_scale[:, k]
                if np.abs(s[:, 0] - s[:, 2]).max() > 1e-6:
                    raise BakeError(f"control {name!r} would need a different scale across its segment's two side "
                                    "axes: the bake has no closed form for that stretch; bake with Bones: Stretch, "
                                    "Volume or Rigid")
                linear = linear * s[:, None, :]
            target[:, :3, :3] = linear
            target[:, :3, 3] = joints_as[:, self.head_joint[k]]
            offset = self._offset(pose_as[self.above[name]], name)
            basis = np.linalg.inv(offset) @ target
            channels = basis_channels(basis)
            if np.abs(channels[:, 7:]).max() <= 1e-6 * self.size:
                channels[:, 7:] = 0.0  # its head held where its links put it
            out[:, m] = channels
            pose_as[name] = target
        make_continuous(out[:, :, :4])
        converted = dict(result)
        converted["channels"] = out
        converted["rotation"], converted["scale"], converted["location"] = out[..., :4], out[..., 4:7], out[..., 7:]
        return converted

    def sparse(self, converted, tolerance, forced=()):
        """Sparse keys of the controls' channels (converted: convert()'s): fit_channels'."""
        return fit_channels(converted["channels"], tolerance, forced, self.size)

    def _offset(self, above_pose_as, name):
        """(F, 4, 4): where control `name` stands with an identity basis, its keyed control above posed
        as above_pose_as: through the links between, each rigid (pose = parent's . rest_parent^-1 . rest)."""
        pose, parent = above_pose_as, self.above[name]
        for bone in self.paths[name] + [name]:
            pose = pose @ (np.linalg.inv(self.rest_as[parent]) @ self.rest_as[bone])
            parent = bone
        return pose


def _mat(bone):
    return np.array(bone.matrix_local, dtype=np.float64)


class _Rig:
    def __init__(self, arm, allowed):
        self.arm, self.allowed = arm, set(allowed)
        self.bones = arm.data.bones
        self.facts = rig_safety.read_bone_facts(arm)
        self.chains = rig_safety._chain_members(self.facts)

    def touchable(self, name):
        return name in self.allowed or rig_safety._reason(self.facts[name], self.chains) is None

    def span(self, name):
        """A bone's rest head and the point at minus and plus its length along its y axis."""
        m = _mat(self.bones[name])
        head, y = m[:3, 3], m[:3, 1] / np.linalg.norm(m[:3, 1])
        return head, head - self.bones[name].length * y, head + self.bones[name].length * y

    def span_table(self, names):
        """span() of many bones at once: (heads, minus, plus), each (N, 3), read in bulk."""
        bones = self.bones
        row_of = {name: k for k, name in enumerate(bones.keys())}
        rows = [row_of[n] for n in names]
        m = np.empty(len(bones) * 16, np.float32)
        bones.foreach_get("matrix_local", m)
        m = m.reshape(-1, 4, 4).transpose(0, 2, 1)[rows].astype(np.float64)
        length = np.empty(len(bones), np.float32)
        bones.foreach_get("length", length)
        length = length[rows].astype(np.float64)
        heads, y = m[:, :3, 3], m[:, :3, 1] / np.linalg.norm(m[:, :3, 1], axis=1, keepdims=True)
        return heads, heads - length[:, None] * y, heads + length[:, None] * y

    def spans(self, name, a, b, tolerance):
        """Which end of segment (a, b) the control's head sits at (0 or 1) when it spans it, else None."""
        head, minus, plus = self.span(name)
        for end, (h, other) in enumerate(((a, b), (b, a))):
            if np.linalg.norm(head - h) <= tolerance and min(np.linalg.norm(minus - other),
                                                             np.linalg.norm(plus - other)) <= tolerance:
                return end
        return None

    def posed_or_animated(self, name):
        pb = self.arm.pose.bones[name]
        posed = (max(abs(v) for v in pb.location) > POSE_TOLERANCE
                 or max(abs(v - 1.0) for v in pb.scale) > POSE_TOLERANCE
                 or pb.matrix_basis.to_quaternion().angle > POSE_TOLERANCE)
        if posed:
            return "is posed"
        keyed = compat.bone_keyed_channels(self.arm, name)
        if keyed:
            return f"has keys on its {keyed[0]}"
        if self.facts[name].driven_channels:
            return f"has a driver on its {self.facts[name].driven_channels[0]}"
        return None


def _visible_of(r, name, tolerance):
    """The visible (DEF-) bone a named line end stands for, or None."""
    bones = r.bones
    if name.startswith("DEF-"):
        return name
    if name.startswith("ORG-"):
        twin = "DEF-" + name[4:]
        if twin in bones and np.abs(_mat(bones[twin]) - _mat(bones[name])).max() <= tolerance:
            return twin
        return None
    if not r.touchable(name):
        return None
    for bone in bones:
        if bone.name.startswith("DEF-") and r.spans(name, np.array(bone.head_local), np.array(bone.tail_local),
                                                     tolerance) is not None:
            return bone.name
    return None


def resolve(arm, first, last, allowed=(), context=None):
    """The SpineLine of a body line from `first` to `last` (DEF-, ORG- bones or controls) when it has
    that structure; None when it does not (the caller keeps its own refusal). Raises BakeError (one
    line) when it has it but cannot be baked as the rig stands."""
    from .chain import resolve_body_line
    from .controls import _driver_source
    r = _Rig(arm, allowed)
    bones = r.bones
    if first not in bones or last not in bones:
        return None
    rough = max(sum(b.length for b in bones if b.name.startswith("DEF-")), 1e-9)
    ends = [_visible_of(r, n, SPAN_TOLERANCE * rough) for n in (first, last)]
    if None in ends:
        return None
    deform = {b.name: (b.parent.name if b.parent else None) for b in bones}
    try:
        visible, common = resolve_body_line(deform, ends[0], ends[1])
    except BakeError:
        return None
    if any(not n.startswith("DEF-") for n in visible) or len(visible) < 2:
        return None
    if common != 0:
        if common == len(visible) - 1:
            raise BakeError(f"the body line {first!r}..{last!r} runs down the chain it stands for ({ends[0]!r} lies "
                            f"above {ends[1]!r}): name it from its lower end up")
        return None
    for lower, upper in zip(visible[:-1], visible[1:]):
        if not bones[upper].use_connect:
            return None
    size = sum(bones[n].length for n in visible)
    tolerance = SPAN_TOLERANCE * size
    # Each visible segment's control: a control whose head is at one end and whose y axis reaches
    # the other.
    candidates = [b.name for b in bones if r.touchable(b.name)]
    heads, minus, plus = r.span_table(candidates)
    segment_controls, head_joint = [], []
    for k, name in enumerate(visible):
        a, b = np.array(bones[name].head_local), np.array(bones[name].tail_local)

        def near(points, p):
            return np.linalg.norm(points - p, axis=1) <= tolerance
        at = [near(heads, h) & (near(minus, other) | near(plus, other)) for h, other in ((a, b), (b, a))]
        found = [(candidates[i], end) for end in (0, 1) for i in np.flatnonzero(at[end])]
        if not found:
            return None
        # (several: the one nearest its segment's own length)
        c, end = min(found, key=lambda ce: abs(bones[ce[0]].length - bones[name].length))
        segment_controls.append(c)
        head_joint.append(k + end)
    if len(set(segment_controls)) != len(segment_controls):
        return None

    def up(name):
        out, bone = [], bones[name].parent
        while bone is not None:
            out.append(bone.name)
            bone = bone.parent
        return out
    ups = {c: up(c) for c in segment_controls}
    shared = [b for b in ups[segment_controls[0]] if all(b in ups[c] for c in segment_controls[1:])]
    anchor = next((b for b in shared if r.touchable(b)), None)
    if anchor is None:
        return None
    keyed = set(segment_controls) | {anchor}
    above, paths = {}, {}
    for c in segment_controls:
        path = []
        for b in ups[c]:
            if b in keyed:
                above[c] = b
                break
            if r.touchable(b):
                raise BakeError(f"control {b!r} lies between the controls {c!r} and {anchor!r} that move the body line "
                                f"{first!r}..{last!r} but does not carry any part of it: name the controls")
            path.append(b)
        paths[c] = path[::-1]
    if not any(above[c] == anchor for c in segment_controls):
        return None
    # The links: rigid rest offsets (no pose, driver or keys of their own; their constraints copy
    # the local transform of bones at rest).
    for c in segment_controls:
        for link in paths[c]:
            pb, bone = arm.pose.bones[link], bones[link]
            where = f"bone {link!r} (between the controls {above[c]!r} and {c!r})"
            own = r.posed_or_animated(link)
            if own:
                raise BakeError(f"{where} {own}: the controls do not hang from each other rigidly, so the bake has "
                                "no closed form for them")
            if not bone.use_inherit_rotation:
                raise BakeError(f"{where} does not inherit rotation: the bake has no closed form for its controls")
            for con in pb.constraints:
                driven = _driver_source(arm, link, con) is not None
                if not (con.enabled and con.influence > 0.0) and not driven:
                    continue
                what = f"{con.name!r} ({con.type}, {con.influence:.0%}" + \
                       (f" of {con.subtarget!r}" if getattr(con, "subtarget", "") else "") + ")"
                local = (con.type in LINK_COPIES and getattr(con, "target", None) == arm and con.subtarget in bones
                         and con.owner_space == 'LOCAL' and con.target_space == 'LOCAL')
                if not local:
                    raise BakeError(f"{where} is moved by its constraint {what}: the controls do not hang from each "
                                    "other rigidly, so the bake has no closed form for them")
                source = r.posed_or_animated(con.subtarget)
                if source:
                    raise BakeError(f"bone {con.subtarget!r} {source}: {link!r} copies it ({what}), so the links "
                                    f"between the controls move with it and the bake has no closed form; clear "
                                    f"{con.subtarget!r}'s pose and keys first (and those of the bones the other "
                                    "links copy)")
    # The controls.
    for c in [anchor] + segment_controls:
        pb, bone = arm.pose.bones[c], bones[c]
        if pb.rotation_mode != 'QUATERNION':
            raise BakeError(f"control {c!r} rotates in {pb.rotation_mode} (Euler or axis-angle): a bake keys "
                            "quaternions and keeps the controls' rotation modes, so it only keys quaternion controls "
                            "for now; set its rotation mode to Quaternion to bake it")
        if not (bone.use_inherit_rotation and bone.use_local_location):
            raise BakeError(f"control {c!r} does not inherit rotation or does not use local location: the bake has "
                            "no closed form for it")
    pa = arm.pose.bones[anchor]
    keyed_channels = [k for k in compat.bone_keyed_channels(arm, anchor) if k != "location"]
    if (max(abs(v - 1.0) for v in pa.scale) > POSE_TOLERANCE
            or pa.matrix_basis.to_quaternion().angle > POSE_TOLERANCE or keyed_channels
            or r.facts[anchor].driven_channels):
        raise BakeError(f"control {anchor!r} is rotated or scaled (or has rotation or scale keys or drivers): the bake "
                        f"moves it by its location only and keeps its rest rotation; clear its rotation and scale first")
    # The anchor's parent as Blender evaluates it now (the probe, run first, evaluates the rig: the
    # anchor's parent does not depend on the controls it poses).
    parent = bones[anchor].parent
    if context is not None:
        probe(context, arm, SpineLine(
            visible=visible, segment_controls=segment_controls, anchor=anchor, controls=[anchor] + segment_controls,
            topdown=_topdown(anchor, segment_controls, above), asked=[first, last],
            rest_seg_as=np.array([_mat(bones[n]) for n in visible]), head_joint=head_joint,
            scaled=_scaled(segment_controls, above), paths=paths, above=above,
            rest_as=_rests(bones, anchor, segment_controls, paths), anchor_parent_as=np.eye(4), size=size,
            bone_lengths=[bones[n].length for n in visible]), parent.name if parent is not None else None)
    if parent is not None:
        parent_as = np.array(arm.pose.bones[parent.name].matrix, dtype=np.float64) @ np.linalg.inv(_mat(parent))
        if np.abs(np.linalg.norm(parent_as[:3, :3], axis=0) - 1.0).max() > POSE_TOLERANCE:
            raise BakeError(f"bone {parent.name!r}, the parent of control {anchor!r}, is scaled: the bake has no closed "
                            "form for the controls below it")
    else:
        parent_as = np.eye(4)
    return SpineLine(visible=visible, segment_controls=segment_controls, anchor=anchor,
                     controls=[anchor] + segment_controls, topdown=_topdown(anchor, segment_controls, above),
                     asked=[first, last], rest_seg_as=np.array([_mat(bones[n]) for n in visible]),
                     head_joint=head_joint, scaled=_scaled(segment_controls, above), paths=paths, above=above,
                     rest_as=_rests(bones, anchor, segment_controls, paths), anchor_parent_as=parent_as, size=size,
                     bone_lengths=[bones[n].length for n in visible])


def _topdown(anchor, segment_controls, above):
    """The anchor, then the segments' controls each after the control it hangs from."""
    ordered = [anchor]
    while len(ordered) < len(segment_controls) + 1:
        ordered += [c for c in segment_controls if c not in ordered and above[c] in ordered]
    return ordered


def _scaled(segment_controls, above):
    """Per segment control, whether it takes its segment's stretch (no control hangs from it)."""
    has_below = {above[c] for c in segment_controls}
    return [c not in has_below for c in segment_controls]


def _rests(bones, anchor, segment_controls, paths):
    return {b: _mat(bones[b]) for b in [anchor] + segment_controls + [l for c in segment_controls for l in paths[c]]}


def _probe_pose(line):
    """A test pose of the virtual chain (every segment turned, the root moved, the ends stretched) as
    the core's result gives one frame: rotation, scale, joints_as."""
    n = len(line.visible)
    rest = line.rest_seg_as
    axis = np.array([1.0, 0.4, 0.25]) / np.linalg.norm([1.0, 0.4, 0.25])
    angles = 0.15 + 0.1 * np.arange(n)
    rot = np.column_stack([np.cos(angles / 2), np.sin(angles / 2)[:, None] * axis[None, :]])
    scale = np.tile([1.0, 1.15, 1.0], (n, 1))
    local_r = quat_matrices(rot)
    joints = [rest[0, :3, 3] + line.size * np.array([0.05, 0.03, -0.02])]
    world = rest[0, :3, :3] @ local_r[0]
    for k in range(n):
        if k:
            world = world @ (rest[k - 1, :3, :3].T @ rest[k, :3, :3]) @ local_r[k]
        length = line.bone_lengths[k]
        joints.append(joints[-1] + world @ (scale[k] * np.array([0.0, length, 0.0])))
    return {"rotation": rot[None], "scale": scale[None], "joints_as": np.array(joints)[None]}


def probe(context, arm, line, anchor_parent=None):
    """Checks the closed form against Blender's own evaluation of the whole rig: the controls posed as
    the closed form poses them for a test pose of the visible chain, the visible joints evaluated,
    then the controls' channels put back as they were. Raises BakeError when they differ by more than
    PROBE_TOLERANCE of the line's length (the rig moves its visible chain otherwise)."""
    def parent_now():
        if anchor_parent is None:
            return np.eye(4)
        m = np.array(arm.pose.bones[anchor_parent].matrix, dtype=np.float64)
        return m @ np.linalg.inv(_mat(arm.data.bones[anchor_parent]))
    # The anchor's parent as last evaluated; the probe's own evaluation tells whether that was
    # current (the parent does not depend on the controls posed), else it is posed again with it.
    anim = arm.animation_data
    if anim is not None and (anim.action is not None or len(anim.nla_tracks)):
        # Keys written since the last evaluation are applied to the pose by the next one: that one
        # first, so it does not overwrite the probe's pose.
        context.view_layer.update()
    line.anchor_parent_as = parent_now()
    pose = _probe_pose(line)
    saved = []
    for name in line.controls:
        pb = arm.pose.bones[name]
        saved.append((pb, tuple(pb.location), tuple(pb.rotation_quaternion), tuple(pb.scale)))
    try:
        for _ in range(2):
            channels = line.convert(pose)["channels"][0]
            for (pb, *_), c in zip(saved, channels):
                pb.rotation_quaternion, pb.scale, pb.location = c[:4], c[4:7], c[7:]
            context.view_layer.update()
            fresh = parent_now()
            if np.abs(fresh - line.anchor_parent_as).max() <= 1e-9 * max(line.size, 1.0):
                break
            line.anchor_parent_as = fresh
        got = np.array([arm.pose.bones[n].head for n in line.visible] + [arm.pose.bones[line.visible[-1]].tail])
    finally:
        for pb, location, rotation, scale in saved:
            pb.location, pb.rotation_quaternion, pb.scale = location, rotation, scale
        arm.update_tag()  # (evaluated again when next needed: the bake reads no evaluated pose below the anchor)
    off = np.linalg.norm(got - pose["joints_as"][0], axis=1)
    worst = int(np.argmax(off))
    if off[worst] > PROBE_TOLERANCE * line.size:
        bone, end = (line.visible[worst], "head") if worst < len(line.visible) else (line.visible[-1], "tail")
        raise BakeError(f"the controls {', '.join(line.controls)} carry {line.visible[0]}..{line.visible[-1]} as one "
                        f"control per segment, but Blender's evaluation of the rig puts the {end} of {bone!r} "
                        f"{off[worst] / line.size:.1%} of the line's length away from where that closed form puts it: "
                        "the rig moves it otherwise; name the controls")

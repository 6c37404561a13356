# SPDX-License-Identifier: GPL-3.0-or-later
"""Rigify's tail (spines.basic_tail: the Shark's, the Wolf's, the Cat's) solved in closed form
(issue 12, point 3).

The tail's controls (`spine.002 -> spine.001 -> spine` on the Shark, base to tip) are a plain
outward parent chain whose joints are the visible tail's (the DEF/ORG bones hang from tweaks that
sit at the controls' heads, and Stretch-To the next one), the first one under `MCH-ROT-tail`, held
at the body. But each control has Rigify's *curl*: a Copy Rotation, local space to local space, mix
Before Original, of its parent control's X and Z (not Y) rotation (the first control: of
`spine_master.002`). So a control's effective local rotation is

    E_i = XZ(E_{i-1}) . O_i        (O_i: its own channels; E_-1: the master's local rotation)

where XZ(R) is R as Euler angles in the constraint's order (XYZ for quaternion controls) with its Y
angle dropped. The bake solves the controls' line as a plain chain (giving E_i per frame), then keys
O_i = XZ(E_{i-1})^-1 . E_i: Blender's evaluation of the whole rig, curl included, gives back E_i,
so the visible joints are the solve's. The scale channels are the solve's (the curl copies rotation
only); the first control's head stays where the rig holds it (the tail turns about its base).

Refused in one line: a curl that inverts an axis, copies in another Euler order, acts at a partial
or driven influence, or copies a bone other than the control above it (the first one aside), a
master that is posed or animated, and (the probe) a rig whose evaluation does not put the visible
joints where this closed form does.

Coordinate spaces: *_as armature space (Bone.matrix_local, PoseBone.matrix); "local" rotations are
a bone's own channels (matrix_basis), in its rest frame.
"""

from dataclasses import dataclass, replace

import numpy as np

from . import rig_safety
from .chain import resolve_body_line
from .controls import ControlLine
from .errors import BakeError
from .rotations import fit_channels, make_continuous, matrix_quaternions, quat_matrices

JOINT_TOLERANCE = 1e-3  # relative to the line's rest length: joints that are "the same"
POSE_TOLERANCE = 1e-5
PROBE_TOLERANCE = 1e-3  # relative to the line's rest length


def _is_curl(con, arm):
    return (con.type == 'COPY_ROTATION' and getattr(con, "target", None) == arm and con.subtarget
            and con.owner_space == 'LOCAL' and con.target_space == 'LOCAL' and con.mix_mode == 'BEFORE')


def _acting(con):
    return con.enabled and con.influence > 0.0


def xz_part(r, use=(True, False, True)):
    """(..., 3, 3) rotations as Copy Rotation copies them in Euler order XYZ (R = Rz . Ry . Rx, the
    principal angles) with the unused axes' angles set to zero: (..., 3, 3)."""
    x = np.arctan2(r[..., 2, 1], r[..., 2, 2])
    y = np.arctan2(-r[..., 2, 0], np.hypot(r[..., 0, 0], r[..., 1, 0]))
    z = np.arctan2(r[..., 1, 0], r[..., 0, 0])
    x, y, z = (a if u else np.zeros_like(a) for a, u in zip((x, y, z), use))

    def about(axis, angle):  # the right-handed rotation about a coordinate axis
        c, s = np.cos(angle), np.sin(angle)
        m = np.zeros(angle.shape + (3, 3))
        i, j = (axis + 1) % 3, (axis + 2) % 3   # (y, z) for x, (z, x) for y, (x, y) for z
        m[..., axis, axis] = 1.0
        m[..., i, i], m[..., j, j] = c, c
        m[..., i, j], m[..., j, i] = -s, s
        return m
    return about(2, z) @ about(1, y) @ about(0, x)


@dataclass
class TailLine:
    mapping: ControlLine        # the controls, base to tip, as a plain chain (its root held)
    use: list                   # per control, the axes its curl copies (x, y, z)
    master: str                 # the bone the first control's curl copies
    master_r: np.ndarray        # its local rotation (3 x 3), constant over the bake
    visible: list               # the line as named
    size: float                 # the line's rest length

    @property
    def controls(self):
        return self.mapping.names

    def own_rotations(self, effective):
        """(F, n, 4) effective local rotations (w x y z) as the controls' own channels: (F, n, 4)."""
        e = quat_matrices(np.asarray(effective, dtype=np.float64))
        copied = np.empty_like(e)
        copied[:, 0] = xz_part(np.broadcast_to(self.master_r, e[:, 0].shape), self.use[0])
        for i in range(1, e.shape[1]):
            copied[:, i] = xz_part(e[:, i - 1], self.use[i])
        own = matrix_quaternions((np.swapaxes(copied, -1, -2) @ e).reshape(-1, 3, 3)).reshape(e.shape[:2] + (4,))
        make_continuous(own)
        return own

    def convert(self, result):
        """The core's result on the controls' line (their effective rotations) as their own channels."""
        channels = np.array(result["channels"], dtype=np.float64)   # (F, n, 10)
        channels[..., :4] = self.own_rotations(channels[..., :4])
        converted = dict(result)
        converted["channels"] = channels
        converted["rotation"], converted["scale"], converted["location"] = \
            channels[..., :4], channels[..., 4:7], channels[..., 7:]
        converted.pop("sparse", None)
        return converted

    def sparse(self, converted, tolerance, forced=()):
        return fit_channels(converted["channels"], tolerance, forced, self.size)


def _chains_of_curls(arm):
    """{control: its curl constraint} and the curl chains, each base to tip: a control whose curl
    copies its parent, when the parent is a curled control too, continues the parent's chain."""
    curls = {}
    for pb in arm.pose.bones:
        found = [c for c in pb.constraints if _is_curl(c, arm)]
        if found:
            curls[pb.name] = found[0]
    bones = arm.data.bones
    child_of = {}
    for name, con in curls.items():
        parent = bones[name].parent
        if parent is not None and parent.name in curls and con.subtarget == parent.name:
            child_of.setdefault(parent.name, []).append(name)
    chains = []
    for name in curls:
        parent = bones[name].parent
        if parent is not None and parent.name in curls and curls[name].subtarget == parent.name:
            continue  # not a base
        chain = [name]
        while len(child_of.get(chain[-1], [])) == 1:
            chain.append(child_of[chain[-1]][0])
        chains.append(chain)
    return curls, chains


def _joints_as(bones, names):
    """The rest joints of a chain of bones (heads, and the last tail), in armature space: (n + 1, 3)."""
    return np.array([bones[n].head_local for n in names] + [bones[names[-1]].tail_local], dtype=np.float64)


def _same_joints(a, b, tolerance):
    """Whether two joint sets are the same points (in any order)."""
    if len(a) != len(b):
        return False
    d = np.linalg.norm(a[:, None] - b[None], axis=2)
    return bool((d.min(axis=1) <= tolerance).all() and (d.min(axis=0) <= tolerance).all())


def _deform_twins(bones, ends):
    """The DEF- twins (same rest matrix) of a line's two ORG- ends, or None."""
    twins = []
    for name in ends:
        twin = "DEF-" + name[4:] if name.startswith("ORG-") else None
        if twin is None or twin not in bones or np.abs(np.array(bones[twin].matrix_local)
                                                       - np.array(bones[name].matrix_local)).max() > 1e-5:
            return None
        twins.append(twin)
    return twins


def resolve(context, arm, names, allowed=(), ends=None):
    """The tail a body line is (names: the line's bones, in line order; ends: its two ends as named),
    as a TailLine; None when the line is not a curled chain of controls (the other rules then
    apply). Raises BakeError (one line) when it is one that the closed form does not cover. A line
    named by its ORG- bones (which hang from the controls' tweaks, not from each other) stands for
    their DEF- twins' chain."""
    bones = arm.data.bones
    curls, chains = _chains_of_curls(arm)
    if not curls:
        return None
    twins = _deform_twins(bones, ends) if ends is not None else None
    if twins is not None:
        names, _ = resolve_body_line({b.name: (b.parent.name if b.parent else None) for b in bones}, *twins,
                                     f"armature {arm.name!r}")
    line_joints = _joints_as(bones, names)
    size = float(sum(bones[n].length for n in names))
    tolerance = JOINT_TOLERANCE * size
    if all(n in curls for n in names):
        chain = next((c for c in chains if set(names) <= set(c)), None)
        if chain is None:
            return None
        controls = [c for c in chain if c in names]
    else:
        controls = next((c for c in chains if _same_joints(_joints_as(bones, c), line_joints, tolerance)), None)
        if controls is None:
            return None
    where = f"the tail {controls[0]!r}..{controls[-1]!r}"
    pose = arm.pose.bones
    facts = rig_safety.read_bone_facts(arm, controls)
    use = []
    for k, name in enumerate(controls):
        con = curls[name]
        what = f"the constraint {con.name!r} (COPY_ROTATION of {con.subtarget!r}) on {name!r}"
        driven_con = next((c for c in facts[name].constraints if c.name == con.name), None)
        if driven_con is not None and driven_con.driven:
            raise BakeError(f"{where}: {what} has a driven influence: the bake has no closed form for it")
        if not con.enabled or con.influence < rig_safety.FULL_INFLUENCE:
            raise BakeError(f"{where}: {what} acts at {con.influence:.0%}: the bake has a closed form for the curl "
                            "at full influence only")
        if con.invert_x or con.invert_y or con.invert_z:
            raise BakeError(f"{where}: {what} inverts an axis: the bake has no closed form for it")
        if con.euler_order not in ('AUTO', 'XYZ') or pose[name].rotation_mode != 'QUATERNION':
            raise BakeError(f"{where}: {what} copies in Euler order {con.euler_order} (control in "
                            f"{pose[name].rotation_mode}): the bake has a closed form for order XYZ only")
        others = [c for c in pose[name].constraints if c.name != con.name and _acting(c)]
        if others:
            raise BakeError(f"{where}: {name!r} is also moved by its constraint {others[0].name!r} "
                            f"({others[0].type}): the bake has no closed form for it")
        if k and (bones[name].parent is None or bones[name].parent.name != controls[k - 1]):
            raise BakeError(f"{where}: {name!r} is not a child of {controls[k - 1]!r}: name the tail's controls")
        if k and np.linalg.norm(np.array(bones[name].head_local) - np.array(bones[controls[k - 1]].tail_local)) > tolerance:
            raise BakeError(f"{where}: {name!r} does not start at the end of {controls[k - 1]!r}: the bake has no "
                            "closed form for it")
        if max(abs(v) for v in pose[name].location) > POSE_TOLERANCE:
            raise BakeError(f"{where}: control {name!r} is moved off its joint (location "
                            f"{tuple(round(v, 4) for v in pose[name].location)}): clear its location first")
        use.append((bool(con.use_x), bool(con.use_y), bool(con.use_z)))
    master = curls[controls[0]].subtarget
    if master not in bones:
        raise BakeError(f"{where}: its first control copies {master!r}, which the armature does not have")
    from . import compat  # (bpy: the rest of this module needs none)
    mpb = pose[master]
    keyed = compat.bone_keyed_channels(arm, master)
    if keyed or any(_acting(c) for c in mpb.constraints):
        why = f"has keys on its {keyed[0]}" if keyed else "is constrained"
        raise BakeError(f"{where}: its first control curls with {master!r}, which {why}: clear {master!r}'s keys "
                        "and constraints to bake the tail")
    master_r = np.array(mpb.matrix_basis.to_3x3(), dtype=np.float64)
    # Safety: the controls keyed must be ones the rig lets a bake touch (the curl aside: it adds to
    # their own rotation, it does not override it).
    for name in controls:
        facts[name] = replace(facts[name], constraints=tuple(c for c in facts[name].constraints
                                                               if c.name != curls[name].name))
    message = rig_safety.refusal(facts, controls, allowed, f"armature {arm.name!r}")
    if message is not None:
        raise BakeError(message)
    mapping = ControlLine(names=list(controls), common=0, inherit_scale=[bones[n].inherit_scale for n in controls],
                          connected=[True] * len(controls), asked=list(names))
    line = TailLine(mapping=mapping, use=use, master=master, master_r=master_r, visible=list(names), size=size)
    probe(context, arm, line)
    return line


def probe(context, arm, line):
    """Checks the closed form against Blender's own evaluation of the whole rig: the controls posed
    as it poses them for a test pose of their line (each turned about a different axis), the rig
    evaluated, the visible joints compared with the plain chain's, then the controls' channels put
    back as they were. Raises BakeError beyond PROBE_TOLERANCE of the line's length."""
    bones, names = arm.data.bones, line.controls
    n = len(names)
    axis = np.array([0.8, 0.35, 0.5]) / np.linalg.norm([0.8, 0.35, 0.5])
    angles = 0.2 + 0.12 * np.arange(n)
    effective = np.column_stack([np.cos(angles / 2), np.sin(angles / 2)[:, None] * axis[None, :]])[None]
    own = line.own_rotations(effective)[0]
    anim = arm.animation_data
    if anim is not None and (anim.action is not None or len(anim.nla_tracks)):
        context.view_layer.update()  # (keys written since the last evaluation, applied first)
    saved = [(arm.pose.bones[c], tuple(arm.pose.bones[c].rotation_quaternion)) for c in names]
    try:
        for (pb, _), q in zip(saved, own):
            pb.rotation_quaternion = q
        context.view_layer.update()
        parent = bones[names[0]].parent
        parent_pose = np.array(arm.pose.bones[parent.name].matrix, dtype=np.float64) if parent else np.eye(4)
        parent_rest = np.array(parent.matrix_local, dtype=np.float64) if parent else np.eye(4)
        got = _joints_of_pose(arm, line.visible)
    finally:
        for pb, q in saved:
            pb.rotation_quaternion = q
        arm.update_tag()
    # The plain chain's joints: each control's effective rotation about its held head.
    rest = [np.array(bones[c].matrix_local, dtype=np.float64) for c in names]
    local_r = quat_matrices(effective[0])
    pose_as, joints = None, []
    for k in range(n):
        basis = np.eye(4)
        basis[:3, :3] = local_r[k]
        above, above_rest = (parent_pose, parent_rest) if k == 0 else (pose_as, rest[k - 1])
        pose_as = above @ np.linalg.inv(above_rest) @ rest[k] @ basis
        joints.append(pose_as[:3, 3])
    joints.append((pose_as @ np.array([0.0, bones[names[-1]].length, 0.0, 1.0]))[:3])
    want = np.array(joints)
    off = np.linalg.norm(got[:, None] - want[None], axis=2).min(axis=1)
    worst = int(np.argmax(off))
    if off[worst] > PROBE_TOLERANCE * line.size:
        raise BakeError(f"the controls {', '.join(names)} curl {line.visible[0]}..{line.visible[-1]} as Rigify's tail, "
                        f"but Blender's evaluation of the rig puts a joint of it {off[worst] / line.size:.1%} of the "
                        "line's length away from where that closed form puts it: the rig moves it otherwise; name "
                        "the controls")


def _joints_of_pose(arm, names):
    """The evaluated joints (heads, and the last tail) of a chain named in parent order, in armature space."""
    pb = arm.pose.bones
    return np.array([pb[n].head for n in names] + [pb[names[-1]].tail], dtype=np.float64)

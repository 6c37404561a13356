# SPDX-License-Identifier: GPL-3.0-or-later
"""A body line named by what the animator sees, baked on the controls that move it (issue 12, point 2).

On a production rig (a generated Rigify rig) the visible chain is made of bones the rig moves itself:
ORG-/DEF- bones that copy the transform of a control, controls parented to each other through MCH
bones. resolve(...) maps the line's bones to the controls a bake may key, when that mapping is a
*chain in disguise*, solved in closed form exactly as a plain chain:

- a **control** is a bone rig_safety lets a bake touch (visible, no overriding constraint ...);
- a **follower** is a bone whose last acting constraint is a Copy Transforms at full influence in
  world space (mix Replace, from the head) of a bone of this armature with the same rest matrix and
  length, followed until a control: its pose *is* that control's pose. Constraints before it are
  replaced by it whatever they do. So is a bone whose only acting constraint is a full-influence
  Child Of (every channel) of such a bone, when what it multiplies cannot move (no pose, constraint
  or driver of its own or its parents', no control of the line among its parents) and its offset is
  the identity as Blender evaluates it (its inverse set, or cleared, with both at rest);
- a **stretched follower** is such a Copy Transforms follower whose last constraint is a full Stretch
  To aimed at a bone held at its control's tail (the next control, connected, or a connected child
  without constraints) with its rest length the bone's length: its head is the control's head and its
  tail lands on the control's tail, so its joints are the control's (its twist and width are not);
- a **link** is a mechanism bone (MCH- or hidden, with constraints: a bare one is refused by
  rig_safety as before) between two controls of the line with no pose of its own (identity
  channels, no driver, inherits rotation) and either no acting constraint and Inherit Scale Full
  (a rigid rest offset: the child sees its parent's pose), or Inherit Scale None with at most a
  world-space Copy Scale of a bone whose scale is 1 (the child then inherits its parent's rotation
  and position, not its scale: Inherit Scale None in effect).

The controls must form a parent chain through links only, with followers and controls in line
order; the controls keep their settings (Inherit Scale, rotation mode): a bake keys them and changes
nothing else. Anything else is refused in one line naming the bone and its constraint; a bone moved
by an IK chain is told to switch to FK first (naming the switch when a driver drives it).

Coordinate spaces: *_as armature space (Bone.matrix_local, PoseBone.matrix).
"""

from dataclasses import dataclass, field

import numpy as np

from . import rig_safety
from .errors import BakeError

FULL = rig_safety.FULL_INFLUENCE
REST_TOLERANCE = 1e-4   # relative to the line's rest length: rest matrices that are "the same"
POSE_TOLERANCE = 1e-5   # identity channels and links' evaluated poses


class IKRefusal(BakeError):
    """A bone of the line is moved by an IK chain (told before any other refusal)."""


@dataclass
class ControlLine:
    names: list                 # the controls keyed, in line order
    common: int                 # the index of their common ancestor
    inherit_scale: list         # per control, the Inherit Scale its pose follows (a link's None included)
    connected: list             # per control, whether its head is held at the previous control's tail
    follows: dict = field(default_factory=dict)   # {line bone: control} for the followers
    links: list = field(default_factory=list)     # the link bones skipped
    asked: list = field(default_factory=list)     # the line's bones as named


def _evaluated(arm, context):
    """The armature as the depsgraph evaluated it (drivers applied to constraint influences)."""
    return arm.evaluated_get(context.evaluated_depsgraph_get())


def _acting(pose_bone, evaluated_bone):
    """[(constraint, evaluated influence)] of the constraints that act on a bone."""
    out = []
    for c, e in zip(pose_bone.constraints, evaluated_bone.constraints):
        if e.enabled and e.influence > 0.0:
            out.append((c, float(e.influence)))
    return out


def _driver_source(arm, bone_name, constraint):
    """The property that drives a constraint's influence (its driver's first variable's target), as
    a data path, or None."""
    import bpy
    anim = arm.animation_data
    if anim is None:
        return None
    path = (f'pose.bones["{bpy.utils.escape_identifier(bone_name)}"].constraints'
            f'["{bpy.utils.escape_identifier(constraint.name)}"].influence')
    for fc in anim.drivers:
        if fc.data_path == path:
            for var in fc.driver.variables:
                for t in var.targets:
                    if t.data_path:
                        return t.data_path
    return None


def _copies_whole(c, arm):
    return (c.type == 'COPY_TRANSFORMS' and c.target == arm and c.subtarget and c.owner_space == 'WORLD'
            and c.target_space == 'WORLD' and c.mix_mode == 'REPLACE' and c.head_tail == 0.0)


def _same_rest(a, b, size):
    ma, mb = np.array(a.matrix_local), np.array(b.matrix_local)
    return np.abs(ma - mb).max() <= REST_TOLERANCE * size and abs(a.length - b.length) <= REST_TOLERANCE * size


def _identity_channels(pb):
    return (max(abs(v) for v in pb.location) <= POSE_TOLERANCE
            and max(abs(v - 1.0) for v in pb.scale) <= POSE_TOLERANCE
            and pb.matrix_basis.to_quaternion().angle <= POSE_TOLERANCE)


def _ik_of(facts, chains, name):
    """The IK or Spline IK constraint that moves a bone (its own or a chain's it lies in), or None."""
    bone = facts.get(name)
    if bone is not None:
        for c in bone.constraints:
            if c.type in rig_safety.CHAINS and c.acts():
                return c, name
    if name in chains:
        return chains[name]
    return None


class _Resolver:
    def __init__(self, context, arm, allowed):
        self.arm, self.allowed, self.context = arm, set(allowed), context
        self._evaluated = None
        self.facts = rig_safety.read_bone_facts(arm)
        self.chains = rig_safety._chain_members(self.facts)
        self.bones = arm.data.bones
        self.size = max(sum(b.length for b in self.bones), 1e-9)
        self.stretch = {}     # {line bone: (the bone with the Stretch To, the constraint)}
        self.child_of = {}    # {line bone: (the bone with the Child Of, the constraint)}

    @property
    def evaluated(self):
        if self._evaluated is None:
            self._evaluated = _evaluated(self.arm, self.context)
        return self._evaluated

    def touchable(self, name):
        return name in self.allowed or rig_safety._reason(self.facts[name], self.chains) is None

    def reason(self, name):
        return rig_safety._reason(self.facts[name], self.chains)

    def follow(self, name, first=None):
        """The control a bone's pose is, through followers; BakeError when there is none."""
        first = first or name
        seen = []
        while not self.touchable(name):
            seen.append(name)
            pb, eb = self.arm.pose.bones[name], self.evaluated.pose.bones[name]
            ik = _ik_of(self.facts, self.chains, name)
            acting = _acting(pb, eb)
            if ik is not None and not (acting and _copies_whole(acting[-1][0], self.arm)
                                       and acting[-1][1] >= FULL):
                c, owner = ik
                via = f"follows {name!r}, which " if name != first else ""
                raise (IKRefusal if name != first else BakeError)(f"bone {first!r} {via}is moved by the {c.type} constraint {c.name!r} on bone {owner!r}: "
                                f"{self._switch_hint(seen)}, then bake again")
            if not acting:
                raise BakeError(f"bone {first!r} {self.reason(first)} but no constraint moves it to a control: "
                                f"name its controls, or pass --allow-bone {first} to key it anyway")
            c, influence = acting[-1]
            if c.type == 'CHILD_OF' and influence >= FULL:
                name = self._child_of(name, first, seen, acting)
                continue
            if c.type == 'STRETCH_TO' and influence >= FULL and len(acting) > 1 and first not in self.stretch:
                self.stretch[first] = (name, c)  # its head the control's, its tail on c's target: checked in resolve
                then = f" before its {c.name!r} (STRETCH_TO) to {c.subtarget!r}"
                c, influence = acting[-2]
            else:
                then = ""
            if not (_copies_whole(c, self.arm) and influence >= FULL):
                what = f"{c.name!r} ({c.type}" + (f", {influence:.0%}" if influence < FULL else "") + ")"
                what += then
                via = f"follows {name!r}, which " if name != first else ""
                raise BakeError(f"bone {first!r} {via}is moved by its constraint {what}: it is not one control's "
                                "pose, so the bake has no closed form for it; name the controls that move it")
            target = c.subtarget
            if target in seen or target not in self.bones:
                raise BakeError(f"bone {first!r} copies the transforms of {target!r}{then}, which is not a bone of "
                                f"armature {self.arm.name!r} (or copies itself)")
            if not _same_rest(self.bones[name], self.bones[target], self.size):
                raise BakeError(f"bone {first!r} copies the transforms of {target!r}{then}, whose rest pose differs "
                                "from its own: name the controls")
            name = target
        return name

    def _child_of(self, name, first, seen, acting):
        """The control a bone follows rigidly by a full-influence Child Of with an identity offset (its pose
        is the control's pose); BakeError (naming the bone and the constraint) otherwise."""
        c = acting[-1][0]
        target = c.subtarget
        via = f"follows {name!r}, which " if name != first else ""
        where = f"bone {first!r} {via}is moved by its constraint {c.name!r} (CHILD_OF of {target!r})"
        if c.target != self.arm or target not in self.bones or target in seen or target == name:
            raise BakeError(f"{where}, which is not another bone of armature {self.arm.name!r}: name the controls")
        channels = [getattr(c, f"use_{kind}_{axis}") for kind in ("location", "rotation", "scale") for axis in "xyz"]
        if not all(channels):
            raise BakeError(f"{where} with some of its location/rotation/scale channels off: it does not follow "
                            f"{target!r} rigidly, so the bake has no closed form for it; name the controls")
        if len(acting) > 1:
            other = acting[0][0]
            raise BakeError(f"{where} after its constraint {other.name!r} ({other.type}): it does not follow "
                            f"{target!r} rigidly, so the bake has no closed form for it; name the controls")
        # What the Child Of multiplies must not move: the bone's own pose and its parents' (no pose, no
        # constraint, no driver; none of them a control of the line: checked in resolve).
        bone = self.bones[name]
        while bone is not None:
            pb, eb = self.arm.pose.bones[bone.name], self.evaluated.pose.bones[bone.name]
            still = (_identity_channels(pb) and not self.facts[bone.name].driven_channels
                     and (bone.name == name or not _acting(pb, eb)))
            if not still:
                whose = "its own pose" if bone.name == name else f"its parent {bone.name!r}"
                raise BakeError(f"{where}, and {whose} has a pose, a constraint or a driver of its own: it does not "
                                f"follow {target!r} rigidly, so the bake has no closed form for it; name the controls")
            bone = bone.parent
        if not _same_rest(self.bones[name], self.bones[target], self.size):
            raise BakeError(f"{where}, whose rest pose differs from its own: its joints are not the control's, so "
                            "the bake has no closed form for it; name the controls")
        # Its offset from the target (world matrix = target's world matrix times a constant): the identity,
        # as Blender evaluates it now.
        follower_as = np.array(self.evaluated.pose.bones[name].matrix)
        target_as = np.array(self.evaluated.pose.bones[target].matrix)
        if np.abs(follower_as - target_as).max() > REST_TOLERANCE * max(self.size, 1.0):
            raise BakeError(f"{where} with an offset from {target!r} (its inverse was set with them apart): it "
                            "is not the control's pose, so the bake has no closed form for it; set its inverse (or "
                            "clear it) with both at rest, or name the controls")
        self.child_of.setdefault(first, (name, c))
        return target

    def _switch_hint(self, seen):
        """'switch ... to FK first', naming the driven switch when the bone's copy is driven."""
        for name in seen:
            pb = self.arm.pose.bones[name]
            for c in pb.constraints:
                source = _driver_source(self.arm, name, c)
                if source is not None:
                    return f"switch the limb to FK first (its IK/FK switch, {source})"
        return "switch the limb to FK first"

    def link(self, name, parent, child):
        """How a bone between the controls `parent` and `child` passes the parent's pose on: 'rigid'
        or 'unscaled'; BakeError when it is not a link."""
        pb, eb, bone = self.arm.pose.bones[name], self.evaluated.pose.bones[name], self.bones[name]
        where = f"bone {name!r} (between the controls {parent!r} and {child!r})"
        acting = _acting(pb, eb)
        facts = self.facts[name]
        if facts.driven_channels:
            raise BakeError(f"{where} has a driver on its {facts.driven_channels[0]}: the controls do not make a "
                            "plain chain, so the bake has no closed form for them")
        for c, influence in acting:
            scale_only = (c.type == 'COPY_SCALE' and c.owner_space == 'WORLD' and c.target_space == 'WORLD'
                          and not c.use_offset and c.use_x and c.use_y and c.use_z and c.target == self.arm
                          and c.subtarget in self.evaluated.pose.bones and bone.inherit_scale == 'NONE')
            if scale_only:
                source = self.evaluated.pose.bones[c.subtarget]
                world = np.array(self.evaluated.matrix_world) @ np.array(source.matrix)
                own = np.array(self.evaluated.matrix_world)
                if np.abs(np.linalg.norm(world[:3, :3], axis=0) - np.linalg.norm(own[:3, :3], axis=0)).max() \
                        <= POSE_TOLERANCE:
                    continue
            what = f"{c.name!r} ({c.type}" + (f", {influence:.0%}" if influence < FULL else "") + \
                   (f" of {c.subtarget!r}" if getattr(c, "subtarget", "") else "") + ")"
            raise BakeError(f"{where} is moved by its constraint {what}: the controls do not make a plain chain, "
                            "so the bake has no closed form for them")
        if not bone.use_inherit_rotation or not _identity_channels(pb):
            raise BakeError(f"{where} has a pose of its own (or does not inherit rotation): the controls do not "
                            "make a plain chain, so the bake has no closed form for them")
        if bone.inherit_scale == 'FULL':
            return 'rigid'
        if bone.inherit_scale == 'NONE':
            return 'unscaled'
        raise BakeError(f"{where} inherits scale {bone.inherit_scale}: the controls do not make a plain chain, "
                        "so the bake has no closed form for them")


def _ancestors(bones, name):
    """The parents of a bone, nearest first."""
    out, bone = [], bones[name].parent
    while bone is not None:
        out.append(bone.name)
        bone = bone.parent
    return out


def _check_stretch(r, arm, name, owner, c, j, controls, connected, top):
    """A line bone whose head is control j's (a full Copy Transforms) and whose Stretch To (on `owner`)
    aims its tail at a bone: exact when that bone's head is held at control j's tail in every pose
    (the next control, connected, or a connected child of control j with no constraint) and the
    Stretch To's rest length is the bone's length (then its tail lands on the target's head). Else
    BakeError naming the bone and the Stretch To."""
    bones = r.bones
    target = c.subtarget
    where = f"bone {name!r} is moved by the constraint {c.name!r} (STRETCH_TO of {target!r})" + \
            (f" on {owner!r}" if owner != name else "")
    control = controls[j]
    if c.target != arm or target not in bones or c.head_tail != 0.0 or getattr(c, "use_bbone_shape", False):
        raise BakeError(f"{where}, which does not aim at a bone's head of armature {arm.name!r}: name the controls")
    held = j >= top and (
        (j + 1 < len(controls) and target == controls[j + 1] and connected[j + 1])
        or (bones[target].parent is not None and bones[target].parent.name == control and bones[target].use_connect
            and not _acting(arm.pose.bones[target], r.evaluated.pose.bones[target])))
    if not held:
        raise BakeError(f"{where}: {target!r} is not held at the tail of the control {control!r} (the next control "
                        "of the line, connected, or a connected child of it), so the bone's tail is not the "
                        "control's; the bake has no closed form for it: name the controls")
    # Its rest length as Blender evaluates it (0 in the file: measured at the first evaluation).
    evaluated = r.evaluated.pose.bones[owner].constraints[c.name]
    length = bones[owner].length
    if abs(float(evaluated.rest_length) - length) > REST_TOLERANCE * r.size:
        raise BakeError(f"{where} with a rest length of {evaluated.rest_length:.4g} where the bone is {length:.4g} "
                        "long: its tail does not reach the control's tail; set the rest length (Reset) or name the "
                        "controls")


def resolve(context, arm, names, common, allowed=()):
    """The controls that move a body line (names, in line order, with their common ancestor's index),
    as a ControlLine; None when every bone of the line may be keyed itself (the plain case). Raises
    BakeError (one line) when the line is moved otherwise."""
    if not rig_safety.untouchable(rig_safety.read_bone_facts(arm, names), names, allowed):
        return None  # (cheap: the line's own facts only)
    r = _Resolver(context, arm, allowed)
    # Each line bone: itself when a control, the control it follows, or (None) a candidate link.
    mapped = []
    for name in names:
        if r.touchable(name):
            mapped.append(name)
            continue
        # Only Rigify-style bones with constraints of their own are followed or taken as links: any
        # other bone the rig protects (a bare MCH- bone, a driven channel ...) is refused by
        # rig_safety as before, without evaluating the depsgraph (which would flush drivers).
        constrained = any(c.enabled for c in arm.pose.bones[name].constraints)
        mechanism = name.startswith(("MCH-", "ORG-", "DEF-")) or bool(r.facts[name].hidden_collections())
        if not (mechanism and constrained):
            return None
        try:
            mapped.append(r.follow(name))
        except IKRefusal:
            raise
        except BakeError as refusal:
            mapped.append((None, refusal))  # maybe a link between two controls (else refused below)
    refusals = [m[1] for m in mapped if isinstance(m, tuple)]
    if len(refusals) == len(mapped):
        raise refusals[0]
    # The controls in line order (a control followed by consecutive bones counts once).
    controls, follows = [], {}
    for name, m in zip(names, mapped):
        if isinstance(m, tuple):
            continue
        if m != name:
            follows[name] = m
        if not controls or controls[-1] != m:
            controls.append(m)
    if len(set(controls)) != len(controls):
        raise BakeError(f"the body line {names[0]!r}..{names[-1]!r} maps to the controls {', '.join(controls)}, "
                        "which repeat: name the controls")
    bones = r.bones

    def up_to_control(name):
        """The bones from a control's parent up to the next bone that is not a link candidate."""
        out, bone = [], bones[name].parent
        while bone is not None and not r.touchable(bone.name) and bone.name not in follows:
            out.append(bone.name)
            bone = bone.parent
        return out, (bone.name if bone is not None else None)

    # Effective parents: each control's nearest control ancestor through non-control bones.
    top = 0
    while top + 1 < len(controls) and up_to_control(controls[top])[1] == controls[top + 1]:
        top += 1  # controls before the common ancestor point back towards it
    k = top
    while k + 1 < len(controls) and up_to_control(controls[k + 1])[1] == controls[k]:
        k += 1
    if k != len(controls) - 1:
        a, b = controls[k], controls[k + 1]
        for name, m in zip(names, mapped):
            if isinstance(m, tuple):  # a line bone that is neither a control nor follows one says why
                raise m[1]
        stretched = [(n, c) for n, (_, c) in r.stretch.items() if n in follows]
        how = ""
        if stretched:
            n, c = stretched[0]
            how = (f"bone {n!r} is moved by its constraint {c.name!r} (STRETCH_TO of {c.subtarget!r}) after copying "
                   f"{follows[n]!r}, and ")
        raise BakeError(f"{how}the controls {a!r} and {b!r} that move the body line are not parent and child "
                        "(through mechanism bones only): bake the line in parts, one chain of controls each, or "
                        "name the controls")
    inherit, connected, links = [], [], []
    for i, name in enumerate(controls):
        bone = bones[name]
        if i == top:
            inherit.append(bone.inherit_scale)
            connected.append(bool(bone.use_connect and bone.parent is not None))
            continue
        parent = controls[i + 1] if i < top else controls[i - 1]
        child = name
        between, _ = up_to_control(child)
        kinds = [r.link(n, parent, child) for n in between]
        links += between
        mode = bone.inherit_scale
        if 'unscaled' in kinds:
            if mode != 'FULL':
                raise BakeError(f"control {child!r} inherits scale {mode} from a mechanism bone that drops its "
                                f"parent's scale: the bake has no closed form for it")
            mode = 'NONE'
        inherit.append(mode)
        chain_up = [child] + between  # child, its parent, ..., the last link (its parent is `parent`)
        held = bool(chain_up[-1] in bones and bones[chain_up[-1]].use_connect)
        for lower, upper in zip(chain_up[:-1], chain_up[1:]):
            lb = bones[lower]
            if lb.use_connect:
                continue
            held = held and (lb.head_local - bones[upper].head_local).length <= REST_TOLERANCE * r.size \
                and max(abs(v) for v in arm.pose.bones[lower].location) <= POSE_TOLERANCE
        connected.append(held if between else bool(bone.use_connect))
    for name, m in zip(names, mapped):
        if isinstance(m, tuple) and name not in links:  # not between two controls: refused as it was
            raise m[1]
    for name, (owner, c) in r.child_of.items():
        if name not in follows:
            continue
        moved = [a for a in _ancestors(bones, owner) if a in controls]
        if moved:
            raise BakeError(f"bone {name!r} is moved by the constraint {c.name!r} (CHILD_OF of {c.subtarget!r}) on "
                            f"{owner!r}, whose parent {moved[0]!r} is a control of the line: it does not follow "
                            f"{c.subtarget!r} rigidly, so the bake has no closed form for it; name the controls")
    for name, (owner, c) in r.stretch.items():
        if name in follows:
            _check_stretch(r, arm, name, owner, c, controls.index(follows[name]), controls, connected, top)
    return ControlLine(names=controls, common=top, inherit_scale=inherit, connected=connected, follows=follows,
                       links=links, asked=list(names))

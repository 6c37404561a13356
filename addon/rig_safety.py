# SPDX-License-Identifier: GPL-3.0-or-later
"""Never damage a rig: which bones a bake must not key or change, and the one line refusing them.

A bake keys the body line's bones (rotation, scale, location) and may change their rotation mode
and Inherit Scale. That is only safe on bones the animator poses by hand. A bone is untouchable
when the rig moves it itself:
  (a) an enabled constraint with influence > 0 overrides its transform (Copy Transforms, Child Of,
      Armature, Stretch To, the trackers ..., and Copy Rotation/Location/Scale at full influence);
  (b) it lies in an IK or Spline IK chain (the owner and its chain_count - 1 ancestors; 0: up to
      the root);
  (c) its name says it is one of Rigify's mechanism, original or deform bones (MCH-, ORG-, DEF-);
  (d) all its bone collections are hidden (a bone in no collection is visible);
  (e) a driver drives one of its transform channels.
A bone the user names and allows is touchable whatever the rules say.

The rules work on plain data (BoneFacts, ConstraintFacts: no bpy at module level, testable on
plain Python); read_bone_facts and check_untouched read an armature object in Blender.
"""

import shlex
from dataclasses import dataclass, field

from .errors import BakeError

# Constraints that replace (or bend) the bone's own transform at any influence above 0.
OVERRIDING = frozenset({
    "COPY_TRANSFORMS", "CHILD_OF", "ARMATURE", "STRETCH_TO", "DAMPED_TRACK", "TRACK_TO", "LOCKED_TRACK",
    "TRANSFORM", "ACTION", "FOLLOW_PATH", "CLAMP_TO", "SHRINKWRAP", "PIVOT", "FLOOR", "OBJECT_SOLVER",
    "FOLLOW_TRACK", "CAMERA_SOLVER", "TRANSFORM_CACHE", "GEOMETRY_ATTRIBUTE"})
# Constraints that replace one channel only at full influence (below it the bone's own value still
# counts for the rest).
OVERRIDING_AT_FULL = frozenset({"COPY_ROTATION", "COPY_LOCATION", "COPY_SCALE"})
FULL_INFLUENCE = 0.999
# Constraints that move a chain of bones: the owner and its chain_count - 1 ancestors.
CHAINS = frozenset({"IK", "SPLINE_IK"})
# Limit constraints clip the bone's own transform into a range, and Maintain Volume scales its side
# axes from its own stretch: they clip, they do not override, so the bone stays the animator's.
CLIPPING = frozenset({"LIMIT_DISTANCE", "LIMIT_LOCATION", "LIMIT_ROTATION", "LIMIT_SCALE", "MAINTAIN_VOLUME"})
# Any other kind (one this add-on does not know) counts as overriding: refusing is the safe side.

RIGIFY_PREFIXES = (("MCH-", "mechanism"), ("ORG-", "original"), ("DEF-", "deform"))

TRANSFORM_CHANNELS = ("location", "rotation_quaternion", "rotation_euler", "rotation_axis_angle", "scale")


@dataclass(frozen=True)
class ConstraintFacts:
    name: str
    type: str                   # Blender's identifier: 'COPY_TRANSFORMS', 'IK', ...
    influence: float = 1.0
    enabled: bool = True        # Constraint.enabled (not muted)
    chain_count: int = 0        # IK, SPLINE_IK: bones in the chain (0: up to the root)
    use_tail: bool = True       # IK: the owner is the chain's last bone; off, the chain starts at its parent
    driven: bool = False        # a driver sets its influence or its enabled flag: it may act at any time

    def acts(self):
        return self.driven or (self.enabled and self.influence > 0.0)

    def overrides(self):
        """Whether it replaces its owner's own transform (chains aside: see chain_members)."""
        if not self.acts() or self.type in CLIPPING or self.type in CHAINS:
            return False
        if self.type in OVERRIDING_AT_FULL:
            return self.driven or self.influence >= FULL_INFLUENCE
        return True


@dataclass(frozen=True)
class BoneFacts:
    name: str
    parent: str = None
    constraints: tuple = ()     # ConstraintFacts, in stack order
    collections: tuple = ()     # (collection name, visible) of each bone collection it is in
    driven_channels: tuple = () # its transform channels that have drivers, e.g. "rotation_euler[2]"

    def hidden_collections(self):
        """The names of its collections when every one of them is hidden, else ()."""
        if self.collections and not any(visible for _, visible in self.collections):
            return tuple(name for name, _ in self.collections)
        return ()


@dataclass
class _Chains:
    """Which bones the acting IK and Spline IK constraints move: {bone: (constraint, owner)}."""
    members: dict = field(default_factory=dict)

    @classmethod
    def of(cls, bones):
        chains = cls()
        for bone in bones.values():
            for c in bone.constraints:
                if c.type not in CHAINS or not c.acts():
                    continue
                count = c.chain_count if c.chain_count > 0 else len(bones)
                if c.type == "IK" and not c.use_tail:
                    count += 1  # the chain is the owner's parent and its ancestors; the owner is kept too
                name = bone.name
                for _ in range(count):
                    if name is None or name not in bones:
                        break
                    chains.members.setdefault(name, (c, bone.name))
                    name = bones[name].parent
        return chains


def _reason(bone, chains):
    """Why a bake must not touch this bone (the first rule that holds, as a phrase), or None."""
    for c in bone.constraints:
        if c.overrides():
            return f"is driven by its constraint {c.name!r} ({c.type})"
    if bone.name in chains.members:
        c, owner = chains.members[bone.name]
        if owner == bone.name:
            return f"is driven by its constraint {c.name!r} ({c.type})"
        return f"is in the chain of the constraint {c.name!r} ({c.type}) on bone {owner!r}"
    for prefix, kind in RIGIFY_PREFIXES:
        if bone.name.startswith(prefix):
            return f"is a Rigify {kind} bone ({prefix})"
    hidden = bone.hidden_collections()
    if hidden:
        names = ", ".join(repr(n) for n in hidden)
        return f"is only on the hidden bone collection{'s' if len(hidden) > 1 else ''} {names}"
    if bone.driven_channels:
        return f"has a driver on its {bone.driven_channels[0]}"
    return None


def untouchable(bones, line, allowed=()):
    """[(bone name, reason phrase)] of the line's bones a bake must not touch, in line order.

    bones: BoneFacts of every bone of the armature (a mapping by name, or an iterable); line: the
    names of the bones the bake would key; allowed: names the user allows to be keyed anyway."""
    if not isinstance(bones, dict):
        bones = {b.name: b for b in bones}
    chains = _Chains.of(bones)
    allowed = set(allowed)
    out = []
    for name in line:
        if name in allowed:
            continue
        reason = _reason(bones[name], chains)
        if reason is not None:
            out.append((name, reason))
    return out


def refusal(bones, line, allowed=(), armature_name="the armature"):
    """The one line refusing the bake, or None when every bone of the line may be keyed. An
    allowed name the armature lacks is refused too (a typo would otherwise allow nothing)."""
    if not isinstance(bones, dict):
        bones = {b.name: b for b in bones}
    for name in allowed:
        if name not in bones:
            return f"{armature_name} has no bone named {name!r} (in the bones allowed to be keyed)"
    found = untouchable(bones, line, allowed)
    if not found:
        return None
    name, reason = found[0]
    text = (f"bone {name!r} {reason}: a bake would key a bone the rig moves itself; key its controls "
            f"instead, or pass --allow-bone {shlex.quote(name)} (Allow Bones in the panel) to key it anyway")
    if len(found) > 1:
        others = [n for n, _ in found[1:]]
        shown = ", ".join(others[:5]) + (", ..." if len(others) > 5 else "")
        text += f" (and {len(others)} more: {shown})"
    return text


def bone_list(text):
    """The panel's Allow Bones: names separated by commas, blanks around them dropped."""
    return tuple(name.strip() for name in text.split(",") if name.strip())


# --- Blender ------------------------------------------------------------------------------------

def _driven_paths(arm):
    """The data paths the armature object's drivers write, as {path: [array indices]}."""
    anim = arm.animation_data
    paths = {}
    if anim is not None:
        for fc in anim.drivers:
            paths.setdefault(fc.data_path, []).append(fc.array_index)
    return paths


def read_bone_facts(arm):
    """{name: BoneFacts} of every bone of an armature object: parents, pose constraints, bone
    collections (visible: shown, and so are the collections it is nested in; solo is ignored) and
    the drivers on transform channels and on constraints' influence or enabled flag."""
    import bpy

    def path_of(name):
        return f'pose.bones["{bpy.utils.escape_identifier(name)}"]'

    driven = _driven_paths(arm)
    collections = {}
    for coll in arm.data.collections_all:
        visible = coll.is_visible and coll.is_visible_ancestors
        for bone in coll.bones:
            collections.setdefault(bone.name, []).append((coll.name, visible))
    facts = {}
    for pb in arm.pose.bones:
        name = pb.name
        base = path_of(name) if driven else ""
        constraints = []
        for c in pb.constraints:
            if driven:
                c_base = f'{base}.constraints["{bpy.utils.escape_identifier(c.name)}"]'
                is_driven = any(c_base + "." + p in driven for p in ("influence", "enabled", "mute"))
            else:
                is_driven = False
            constraints.append(ConstraintFacts(
                name=c.name, type=c.type, influence=float(c.influence), enabled=bool(c.enabled),
                chain_count=int(getattr(c, "chain_count", 0)), use_tail=bool(getattr(c, "use_tail", True)),
                driven=is_driven))
        channels = tuple(f"{prop}[{index}]" for prop in TRANSFORM_CHANNELS
                         for index in sorted(driven.get(f"{base}.{prop}", ()))) if driven else ()
        parent = pb.parent
        facts[name] = BoneFacts(name=name, parent=parent.name if parent is not None else None,
                                constraints=tuple(constraints), collections=tuple(collections.get(name, ())),
                                driven_channels=channels)
    return facts


def check_untouched(arm, bone_names, allowed=()):
    """Raises BakeError (one line) when a bake of bone_names would key or change a bone of the
    armature object `arm` that the rig moves itself (see the module's rules), unless allowed."""
    message = refusal(read_bone_facts(arm), bone_names, allowed, f"armature {arm.name!r}")
    if message is not None:
        raise BakeError(message)

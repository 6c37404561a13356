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
from dataclasses import dataclass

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


@dataclass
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
        """Whether it replaces its owner's own transform (chains aside: see _chain_members)."""
        if not self.acts() or self.type in CLIPPING or self.type in CHAINS:
            return False
        if self.type in OVERRIDING_AT_FULL:
            return self.driven or self.influence >= FULL_INFLUENCE
        return True


@dataclass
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


def _chain_members(bones):
    """The bones the acting IK and Spline IK constraints move: {bone name: (constraint, owner name)}
    (the first chain found for a bone)."""
    members = {}
    for bone in bones.values():
        for c in bone.constraints:
            if c.type not in CHAINS or not c.acts():
                continue
            count = c.chain_count if c.chain_count > 0 else None  # None: up to the root
            if count is not None and c.type == "IK" and not c.use_tail:
                count += 1  # the chain is the owner's parent and its ancestors; the owner is kept too
            name, k = bone.name, 0
            while name in bones and (count is None or k < count):
                members.setdefault(name, (c, bone.name))
                name, k = bones[name].parent, k + 1
    return members


def _reason(bone, chains):
    """Why a bake must not touch this bone (the first rule that holds, as a phrase), or None."""
    for c in bone.constraints:
        if c.overrides():
            return f"is driven by its constraint {c.name!r} ({c.type})"
    if bone.name in chains:
        c, owner = chains[bone.name]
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

    bones: BoneFacts of the armature's bones (a mapping by name, or an iterable): every bone, or at
    least the line's and the IK and Spline IK owners with their ancestors (read_bone_facts); line:
    the names of the bones the bake would key; allowed: names the user allows to be keyed anyway."""
    if not isinstance(bones, dict):
        bones = {b.name: b for b in bones}
    chains = _chain_members(bones)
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


def split_bone_path(path):
    """'pose.bones["NAME"].REST' -> ('pose.bones["NAME"]', '.REST') with NAME as escaped in the path
    (quotes and backslashes behind a backslash); None for a path that is not a pose bone's."""
    start = 'pose.bones["'
    if not path.startswith(start):
        return None
    i = len(start)
    while True:
        j = path.find('"', i)
        if j < 0:
            return None
        k = j
        while path[k - 1] == "\\":
            k -= 1
        if (j - k) % 2 == 0:  # not escaped: the name ends here
            return (path[:j + 2], path[j + 2:]) if path[j + 1:j + 2] == "]" else None
        i = j + 1


def bone_list(text):
    """The panel's Allow Bones: names separated by commas, blanks around them dropped."""
    return tuple(name.strip() for name in text.split(",") if name.strip())


# --- Blender ------------------------------------------------------------------------------------

def _drivers_by_bone(arm):
    """The armature object's drivers on pose bones: {'pose.bones["NAME"]': {'.REST': [array indices]}}."""
    anim = arm.animation_data
    out = {}
    if anim is not None:
        for fc in anim.drivers:
            split = split_bone_path(fc.data_path)
            if split is not None:
                out.setdefault(split[0], {}).setdefault(split[1], []).append(fc.array_index)
    return out


def read_bone_facts(arm, line=None):
    """{name: BoneFacts} of an armature object's bones, as the rules need them: for the bones of
    `line` (None: every bone) their pose constraints, bone collections (visible: shown, and so are
    the collections it is nested in; solo is ignored) and drivers on transform channels; off the
    line, only the IK and Spline IK constraints (the chains they move may reach the line) and the
    parents of their owners up to the root. A constraint whose influence or enabled flag has a
    driver is marked driven."""
    import bpy

    escape = bpy.utils.escape_identifier
    pose_bones = arm.pose.bones
    on_line = set(pose_bones.keys()) if line is None else set(line)
    drivers = _drivers_by_bone(arm)
    has_collections = len(arm.data.collections_all) > 0

    def constraint_facts(name, constraints):
        driven = drivers.get(f'pose.bones["{escape(name)}"]', {}) if drivers else {}
        out = []
        for c in constraints:
            base = f'.constraints["{escape(c.name)}"].' if driven else ""
            out.append(ConstraintFacts(
                name=c.name, type=c.type, influence=float(c.influence), enabled=bool(c.enabled),
                chain_count=int(getattr(c, "chain_count", 0)), use_tail=bool(getattr(c, "use_tail", True)),
                driven=bool(driven) and any(base + p in driven for p in ("influence", "enabled", "mute"))))
        return tuple(out), driven

    facts, parents = {}, {}
    for name, pb in zip(pose_bones.keys(), pose_bones):
        if name in on_line:
            constraints, driven = constraint_facts(name, pb.constraints)
            channels = tuple(f"{prop}[{index}]" for prop in TRANSFORM_CHANNELS
                             for index in sorted(driven.get("." + prop, ()))) if driven else ()
            collections = tuple((c.name, c.is_visible and c.is_visible_ancestors)
                                for c in pb.bone.collections) if has_collections else ()
            facts[name] = (constraints, collections, channels)
            if not any(c.type in CHAINS for c in constraints):
                continue
        else:
            chains = [c for c in pb.constraints if c.type in CHAINS]
            if not chains:
                continue
            facts[name] = (constraint_facts(name, chains)[0], (), ())
        bone = pb
        while bone is not None and bone.name not in parents:  # the owner and its ancestors
            parent = bone.parent
            parents[bone.name] = parent.name if parent is not None else None
            bone = parent
    out = {name: BoneFacts(name=name, parent=parents.get(name), constraints=constraints, collections=collections,
                           driven_channels=channels)
           for name, (constraints, collections, channels) in facts.items()}
    for name, parent in parents.items():  # ancestors of an IK owner off the line, with nothing else read
        if name not in out:
            out[name] = BoneFacts(name=name, parent=parent)
    return out


def check_untouched(arm, bone_names, allowed=()):
    """Raises BakeError (one line) when a bake of bone_names would key or change a bone of the
    armature object `arm` that the rig moves itself (see the module's rules), unless allowed."""
    facts = read_bone_facts(arm, bone_names)
    for name in allowed:  # a bone the armature has, even off the line (refusal checks the names)
        if name not in facts and name in arm.pose.bones:
            facts[name] = BoneFacts(name=name)
    message = refusal(facts, bone_names, allowed, f"armature {arm.name!r}")
    if message is not None:
        raise BakeError(message)

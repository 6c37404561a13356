"""Quick Start's body line without Blender (issue 20, point 1): addon/body_line.py on trees shaped
like Rigify's metarigs and generated rigs (the names and the structure as Rigify 5.2's Wolf and
Human have them: tests/blender/test_quick_start_rigs.py checks the real ones) and on plain rigs."""

import pytest

from spacetime_sketch.body_line import ANOTHER, Bone, generated_spine, longest_by_length, metarig_spine, pick
from spacetime_sketch.errors import BakeError


def chain(bones, names, parent, kind="", length=0.1, first_connected=False, **kw):
    """Bones `names`, each the connected child of the one before, the first under `parent`."""
    for k, name in enumerate(names):
        bones[name] = Bone(parent=parent if k == 0 else names[k - 1], length=length,
                           connected=first_connected if k == 0 else True, rigify_type=kind if k == 0 else "", **kw)
    return bones


def wolf():
    """The Wolf metarig's shape: the pelvis spine.004 at the root carrying the spine (spine.004 to
    spine.008), its tail spine.003..spine (a type of its own, off the pelvis' head), the neck and
    head spine.009..spine.011 above, a face under the head whose brow chain has more bones than the
    whole spine, and long legs."""
    bones = {}
    chain(bones, ["spine.004", "spine.005", "spine.006", "spine.007", "spine.008"], None, "spines.basic_spine")
    chain(bones, ["spine.003", "spine.002", "spine.001", "spine"], "spine.004", "spines.basic_tail")
    chain(bones, ["spine.009", "spine.010", "spine.011"], "spine.008", "spines.super_head", first_connected=True)
    chain(bones, ["face"], "spine.011", "faces.super_face", first_connected=True)
    chain(bones, [f"brow.T.R.{k:03d}" for k in range(12)], "face", "", length=0.01)
    chain(bones, ["thigh.L", "shin.L", "foot.L", "toe.L"], "spine.005", "limbs.rear_paw", length=0.5)
    return bones


def human():
    """The Human metarig's shape: no tail; hips `spine` to head `spine.006`; fingers off the hands."""
    bones = {}
    chain(bones, ["spine", "spine.001", "spine.002", "spine.003"], None, "spines.basic_spine", length=0.15)
    chain(bones, ["spine.004", "spine.005", "spine.006"], "spine.003", "spines.super_head", first_connected=True)
    chain(bones, ["upper_arm.L", "forearm.L", "hand.L"], "spine.003", "limbs.arm", length=0.3)
    chain(bones, ["f_index.01.L", "f_index.02.L", "f_index.03.L"], "hand.L", "limbs.super_finger", length=0.03)
    chain(bones, ["thigh.L", "shin.L", "foot.L", "toe.L"], "spine", "limbs.leg", length=0.45)
    return bones


def generated():
    """A generated rig's shape: the ORG- bones keep the metarig's types but are not connected (each
    hangs from its tweak); the DEF- twins are a connected chain from the hips up to the head (hidden,
    as are the ORG- bones); the controls (shown) hang from torso."""
    bones = {"root": Bone(length=1.0), "torso": Bone(parent="root", length=0.2)}
    for name in ("spine_fk", "spine_fk.001", "spine_fk.002", "spine_fk.003", "hips", "chest"):
        bones[name] = Bone(parent="torso", length=0.15)
    for k, kind in enumerate(["spines.basic_spine", "", "", "", "spines.super_head", "", ""]):
        name = "ORG-spine" + (f".{k:03d}" if k else "")
        bones[name] = Bone(parent="torso", length=0.15, rigify_type=kind, shown=False)
    chain(bones, ["DEF-spine", "DEF-spine.001", "DEF-spine.002", "DEF-spine.003", "DEF-spine.004", "DEF-spine.005",
                  "DEF-spine.006"], "root", shown=False)
    chain(bones, ["upper_arm_fk.L", "forearm_fk.L", "hand_fk.L"], "root", length=0.3)
    return bones


def test_a_metarig_with_nothing_chosen_gives_the_spine_from_the_tails_tip_to_the_head():
    line = pick(wolf())
    assert (line.first, line.last, line.chosen) == ("spine", "spine.011", False)
    assert "the metarig's spine, from the tail's tip to the head" in line.phrase()
    assert ANOTHER in line.phrase()
    line = pick(human())  # no tail: from the hips
    assert (line.first, line.last) == ("spine", "spine.006")
    assert "from the hips to the head" in line.why


def test_every_bone_selected_as_a_metarig_comes_is_no_choice():
    bones = wolf()
    everything = sorted(bones)
    for active in ("brow.T.R.003", None):
        line = pick(bones, everything, active=active)
        assert (line.first, line.last, line.chosen) == ("spine", "spine.011", False)


def test_an_unselected_or_hidden_active_bone_is_no_choice():
    bones = wolf()
    line = pick(bones, [], active="brow.T.R.003")
    assert (line.first, line.last, line.chosen) == ("spine", "spine.011", False)
    bones["brow.T.R.003"] = Bone(parent="brow.T.R.002", length=0.01, connected=True, shown=False)
    line = pick(bones, ["brow.T.R.003"], active="brow.T.R.003")  # (hidden: not a selection either)
    assert (line.first, line.last, line.chosen) == ("spine", "spine.011", False)


def test_the_selection_when_there_is_one():
    bones = wolf()
    line = pick(bones, ["spine.011", "spine.005"], active="spine.011")
    assert (line.first, line.last, line.chosen) == ("spine.005", "spine.011", True)  # the ancestor first
    assert ANOTHER not in line.phrase()
    line = pick(bones, ["toe.L", "spine"], active="toe.L")  # neither above the other: the active one is To
    assert (line.first, line.last) == ("spine", "toe.L")
    line = pick(bones, ["spine.009"], active="spine.009")  # one: the longest chain down from it, by length
    assert (line.first, line.last, line.chosen) == ("spine.009", "brow.T.R.011", True)
    with pytest.raises(BakeError, match=r"select two bones .*\(3 are selected\)"):
        pick(bones, ["spine", "spine.001", "spine.002"])


def test_one_selected_bone_starts_the_longest_chain_by_length_below_it():
    bones = human()
    line = pick(bones, ["spine.003"], active="spine.003")
    # Down from spine.003: the arm (0.9 long, then a finger 0.09) beats neck and head (0.3).
    assert (line.first, line.last) == ("spine.003", "f_index.03.L")


def test_a_hidden_tail_leaves_the_line_from_the_hips():
    bones = wolf()
    for name in ("spine.003", "spine.002", "spine.001", "spine"):
        bones[name] = Bone(parent=bones[name].parent, length=0.1, connected=bones[name].connected,
                           rigify_type=bones[name].rigify_type, shown=False)
    assert metarig_spine(bones)[:2] == ("spine.004", "spine.011")


def test_a_generated_rig_gives_its_torso_spine_as_the_bake_drives_it():
    bones = generated()
    assert generated_spine(bones) == ("DEF-spine", "DEF-spine.003")
    asked = []

    def drivable(first, last):
        asked.append((first, last))
        return "spine_fk", "spine_fk.003"
    line = pick(bones, drivable=drivable)
    assert asked == [("DEF-spine", "DEF-spine.003")]
    assert (line.first, line.last) == ("spine_fk", "spine_fk.003")
    assert "space-time curve can drive" in line.why and ANOTHER in line.phrase()
    # When the bake cannot drive it: the longest chain of shown bones (never a hidden DEF or ORG bone).
    line = pick(bones, drivable=lambda first, last: None)
    assert (line.first, line.last) == ("root", "hand_fk.L") and "longest chain of shown bones" in line.why


def test_other_rigs_give_the_longest_chain_by_length_among_shown_bones():
    bones = {}
    chain(bones, ["hips", "spine", "chest", "neck", "head"], None, length=0.3)
    chain(bones, [f"tentacle.{k}" for k in range(10)], "hips", length=0.05)  # more bones, shorter
    line = pick(bones)
    assert (line.first, line.last, line.chosen) == ("hips", "head", False)
    assert "longest chain of shown bones, 1.5 long" in line.why and ANOTHER in line.phrase()
    # The head hidden: the chain ends at the neck. A shown bone under a hidden one starts a chain.
    bones["head"] = Bone(parent="neck", length=0.3, connected=True, shown=False)
    assert longest_by_length(bones) == ("hips", "neck")
    bones["hips"] = Bone(length=0.3, shown=False)
    assert longest_by_length(bones) == ("spine", "neck")
    # Ties: by name, whatever the order the bones come in.
    ties = {"b": Bone(length=1.0), "a": Bone(length=1.0)}
    assert longest_by_length(ties) == longest_by_length(dict(reversed(list(ties.items())))) == ("a", "a")


def test_a_deep_chain_and_nothing_shown():
    deep = {f"b{k}": Bone(parent=f"b{k - 1}" if k else None) for k in range(5000)}
    assert longest_by_length(deep) == ("b0", "b4999")
    with pytest.raises(BakeError, match="every bone of the armature is hidden"):
        pick({"a": Bone(shown=False)})
    with pytest.raises(BakeError, match="has no bones"):
        pick({})

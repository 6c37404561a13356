"""Never damage a rig, on plain data: which bones of a body line a bake must refuse, and the line
that says so (rig_safety's rules, no Blender)."""

import pytest

from spacetime_sketch.rig_safety import (CHAINS, CLIPPING, OVERRIDING, OVERRIDING_AT_FULL, BoneFacts,
                                         ConstraintFacts, bone_list, refusal, split_bone_path, untouchable)

# A chain root -> b0 -> b1 -> b2 -> b3 -> b4; the line is b1..b3.
NAMES = ["root", "b0", "b1", "b2", "b3", "b4"]
LINE = ["b1", "b2", "b3"]


def rig(**extra):
    """BoneFacts of the chain; extra: {bone name: dict of BoneFacts fields}."""
    return [BoneFacts(name=n, parent=NAMES[k - 1] if k else None, **extra.get(n, {})) for k, n in enumerate(NAMES)]


def on(bone, *constraints):
    return rig(**{bone: {"constraints": constraints}})


def refused(bones, line=LINE, allowed=()):
    return [name for name, _ in untouchable(bones, line, allowed)]


def test_a_plain_chain_may_be_baked():
    assert untouchable(rig(), LINE) == [] and refusal(rig(), LINE) is None


@pytest.mark.parametrize("kind", sorted(OVERRIDING))
def test_every_overriding_constraint_refuses_its_bone(kind):
    bones = on("b2", ConstraintFacts("Mine", kind, influence=0.2))
    assert refused(bones) == ["b2"]
    assert untouchable(bones, LINE)[0][1] == f"is driven by its constraint 'Mine' ({kind})"


@pytest.mark.parametrize("kind", sorted(OVERRIDING_AT_FULL))
def test_copy_rotation_location_scale_refuse_at_full_influence_only(kind):
    assert refused(on("b2", ConstraintFacts("Copy", kind, influence=1.0))) == ["b2"]
    assert refused(on("b2", ConstraintFacts("Copy", kind, influence=0.999))) == ["b2"]
    assert refused(on("b2", ConstraintFacts("Copy", kind, influence=0.5))) == []
    assert refused(on("b2", ConstraintFacts("Copy", kind, influence=0.99))) == []


@pytest.mark.parametrize("kind", sorted(CLIPPING))
def test_limits_and_maintain_volume_clip_and_do_not_refuse(kind):
    assert refused(on("b2", ConstraintFacts("Clip", kind, influence=1.0))) == []


def test_a_kind_this_add_on_does_not_know_counts_as_overriding():
    assert refused(on("b2", ConstraintFacts("New", "SOMETHING_NEW"))) == ["b2"]


@pytest.mark.parametrize("kind", sorted(OVERRIDING | OVERRIDING_AT_FULL | CHAINS))
def test_constraints_at_influence_zero_or_disabled_are_ignored(kind):
    assert refused(on("b2", ConstraintFacts("Off", kind, influence=0.0, chain_count=2))) == []
    assert refused(on("b2", ConstraintFacts("Off", kind, influence=1.0, enabled=False, chain_count=2))) == []


def test_a_constraint_with_a_driven_influence_or_switch_counts_as_acting_fully():
    assert refused(on("b2", ConstraintFacts("Switch", "COPY_TRANSFORMS", influence=0.0, driven=True))) == ["b2"]
    assert refused(on("b2", ConstraintFacts("Switch", "COPY_ROTATION", influence=0.5, driven=True))) == ["b2"]
    assert refused(on("b2", ConstraintFacts("Switch", "COPY_ROTATION", enabled=False, driven=True))) == ["b2"]
    assert refused(on("b2", ConstraintFacts("Switch", "LIMIT_ROTATION", driven=True))) == []


@pytest.mark.parametrize("kind", sorted(CHAINS))
@pytest.mark.parametrize("owner, count, expected", [
    ("b4", 1, []),                          # the owner alone: below the line
    ("b4", 2, ["b3"]),                      # the owner and its parent
    ("b4", 3, ["b2", "b3"]),
    ("b4", 0, ["b1", "b2", "b3"]),          # 0: up to the root
    ("b2", 1, ["b2"]),                      # on a line bone: that bone
    ("b2", 2, ["b1", "b2"]),
    ("b2", 0, ["b1", "b2"]),
    ("b0", 0, []),                          # above the line: its chain goes up, away from it
])
def test_ik_and_spline_ik_chains_refuse_the_bones_they_move(kind, owner, count, expected):
    assert refused(on(owner, ConstraintFacts("Chain", kind, chain_count=count))) == expected


def test_an_ik_chain_is_named_with_its_constraint_and_owner():
    bones = on("b4", ConstraintFacts("Leg IK", "IK", chain_count=3))
    assert untouchable(bones, LINE) == [("b2", "is in the chain of the constraint 'Leg IK' (IK) on bone 'b4'"),
                                        ("b3", "is in the chain of the constraint 'Leg IK' (IK) on bone 'b4'")]
    bones = on("b3", ConstraintFacts("Leg IK", "IK", chain_count=1))
    assert untouchable(bones, LINE) == [("b3", "is driven by its constraint 'Leg IK' (IK)")]


def test_an_ik_without_its_tail_moves_one_more_bone_up():
    # use_tail off: the chain starts at the owner's parent (the owner is still kept off limits).
    assert refused(on("b4", ConstraintFacts("IK", "IK", chain_count=1, use_tail=False))) == ["b3"]
    assert refused(on("b4", ConstraintFacts("IK", "IK", chain_count=2, use_tail=False))) == ["b2", "b3"]


@pytest.mark.parametrize("prefix, kind", [("MCH-", "mechanism"), ("ORG-", "original"), ("DEF-", "deform")])
def test_rigify_mechanism_original_and_deform_bones_are_refused(prefix, kind):
    bones = [BoneFacts("root"), BoneFacts(prefix + "spine", "root"), BoneFacts("spine_fk", prefix + "spine")]
    assert untouchable(bones, ["spine_fk", prefix + "spine"]) == [
        (prefix + "spine", f"is a Rigify {kind} bone ({prefix})")]
    # only as a prefix, and case matters: Rigify writes them so
    bones = [BoneFacts("root"), BoneFacts("spine" + prefix, "root"), BoneFacts(prefix.lower() + "x", "root")]
    assert untouchable(bones, ["spine" + prefix, prefix.lower() + "x"]) == []


def test_a_bone_whose_collections_are_all_hidden_is_refused():
    hidden = rig(b2={"collections": (("Mechanism", False),)})
    assert untouchable(hidden, LINE) == [("b2", "is only on the hidden bone collection 'Mechanism'")]
    both = rig(b2={"collections": (("A", False), ("B", False))})
    assert untouchable(both, LINE) == [("b2", "is only on the hidden bone collections 'A', 'B'")]
    one_shown = rig(b2={"collections": (("A", False), ("Body", True))})
    assert untouchable(one_shown, LINE) == []
    assert untouchable(rig(b2={"collections": ()}), LINE) == []  # in no collection: visible


def test_a_driven_transform_channel_refuses_its_bone():
    bones = rig(b3={"driven_channels": ("rotation_euler[2]", "scale[0]")})
    assert untouchable(bones, LINE) == [("b3", "has a driver on its rotation_euler[2]")]


def test_allowed_bones_are_touchable_whatever_the_rules_say():
    bones = rig(b1={"constraints": (ConstraintFacts("Copy Transforms", "COPY_TRANSFORMS"),)},
                b2={"driven_channels": ("location[0]",)},
                b4={"constraints": (ConstraintFacts("IK", "IK", chain_count=2),)})
    assert refused(bones) == ["b1", "b2", "b3"]
    assert refused(bones, allowed=["b1", "b3"]) == ["b2"]
    assert refusal(bones, LINE, ["b1", "b2", "b3"]) is None


def test_an_allowed_name_the_armature_lacks_is_refused():
    assert refusal(rig(), LINE, ["b9"], "armature 'Rig'") == \
        "armature 'Rig' has no bone named 'b9' (in the bones allowed to be keyed)"


def test_allowed_bones_outside_the_line_change_nothing():
    assert refusal(rig(), LINE, ["root", "b4"]) is None


def test_the_refusal_is_one_line_naming_the_bone_and_its_constraint():
    bones = [BoneFacts("torso"), BoneFacts("MCH-spine", "torso",
                                           constraints=(ConstraintFacts("Copy Transforms", "COPY_TRANSFORMS", 0.5),)),
             BoneFacts("spine_fk", "MCH-spine")]
    assert refusal(bones, ["spine_fk", "MCH-spine", "torso"]) == (
        "bone 'MCH-spine' is driven by its constraint 'Copy Transforms' (COPY_TRANSFORMS): a bake would key a "
        "bone the rig moves itself; key its controls instead, or pass --allow-bone MCH-spine (Allow Bones in the "
        "panel) to key it anyway")


def test_a_constraint_is_named_before_the_bone_s_other_reasons():
    # MCH-spine is all of it in a Rigify rig: a constraint, a mechanism name, a hidden collection.
    bones = [BoneFacts("torso"), BoneFacts("MCH-spine", "torso", collections=(("MCH", False),),
                                           constraints=(ConstraintFacts("Limit", "LIMIT_ROTATION"),
                                                        ConstraintFacts("Copy Transforms", "COPY_TRANSFORMS")),
                                           driven_channels=("scale[1]",))]
    assert untouchable(bones, ["MCH-spine"])[0][1] == "is driven by its constraint 'Copy Transforms' (COPY_TRANSFORMS)"
    without = [bones[0], BoneFacts("MCH-spine", "torso", collections=(("MCH", False),))]
    assert untouchable(without, ["MCH-spine"])[0][1] == "is a Rigify mechanism bone (MCH-)"


def test_the_first_bone_in_line_order_is_named_and_the_others_counted():
    names = ["MCH-a", "MCH-b", "MCH-c", "MCH-d", "plain", "MCH-e", "MCH-f", "MCH-g"]
    bones = [BoneFacts(n, names[k - 1] if k else None) for k, n in enumerate(names)]
    line = names[::-1]  # from the tip up: MCH-g comes first
    text = refusal(bones, line)
    assert text.startswith("bone 'MCH-g' is a Rigify mechanism bone (MCH-): ") and "--allow-bone MCH-g " in text
    assert text.endswith(" (and 6 more: MCH-f, MCH-e, MCH-d, MCH-c, MCH-b, ...)") and "\n" not in text
    assert refusal(bones, ["plain", "MCH-d", "MCH-e"]).endswith("to key it anyway (and 1 more: MCH-e)")


def test_a_name_the_shell_must_quote_is_quoted_in_the_hint():
    bones = [BoneFacts("MCH-my spine", constraints=(ConstraintFacts("Child Of", "CHILD_OF"),))]
    assert "--allow-bone 'MCH-my spine' (Allow Bones" in refusal(bones, ["MCH-my spine"])


def test_the_panel_s_allow_bones_list():
    assert bone_list("") == ()
    assert bone_list(" MCH-spine , DEF-spine.001,, ") == ("MCH-spine", "DEF-spine.001")


def test_allow_bone_on_the_command_line_repeats():
    from spacetime_sketch.cli_args import parse

    words = ["bake", "--stroke", "GP", "--armature", "Rig", "--chain", "a:b"]
    assert parse(words).allow_bones == []
    args = parse(words + ["--allow-bone", "MCH-spine", "--allow-bone", "DEF spine.001"])
    assert args.allow_bones == ["MCH-spine", "DEF spine.001"]


def test_driver_paths_are_split_at_the_bone_s_name_as_blender_escapes_it():
    assert split_bone_path('pose.bones["b1"].rotation_euler') == ('pose.bones["b1"]', ".rotation_euler")
    assert split_bone_path('pose.bones["say \\"hi\\"]"].constraints["IK"].influence') == \
        ('pose.bones["say \\"hi\\"]"]', '.constraints["IK"].influence')
    assert split_bone_path('pose.bones["back\\\\"].scale') == ('pose.bones["back\\\\"]', ".scale")
    for other in ("location", 'bones["b1"].hide', 'pose.bones["open', 'pose.bones["b1"x'):
        assert split_bone_path(other) is None

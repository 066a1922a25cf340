import numpy as np
import pytest

from csac_arm.envs.objects import CATEGORIES, PART_CLASSES, TEST_IDS, TRAIN_IDS, draw_instance, make_object, split_ids


@pytest.mark.parametrize("category", CATEGORIES)
def test_object_is_pure_function_of_id(category):
    a, b, c = make_object(category, 1003), make_object(category, 1003), make_object(category, 1004)
    assert a.spec.to_xml() == b.spec.to_xml() and a.params == b.params
    assert a.spec.to_xml() != c.spec.to_xml()


def test_split_is_fixed_and_disjoint():
    assert TRAIN_IDS == (0, 1, 2, 3)
    assert len(TEST_IDS) >= 16 and not set(TRAIN_IDS) & set(TEST_IDS)
    assert split_ids("train") == TRAIN_IDS
    rng = np.random.default_rng(0)
    drawn = {draw_instance("sample", rng) for _ in range(50)}
    assert min(drawn) >= 1_000_000 and not drawn & set(TEST_IDS)
    assert draw_instance("sample", np.random.default_rng(5)) == draw_instance("sample", np.random.default_rng(5))
    with pytest.raises(ValueError, match="split"):
        split_ids("sample")
    with pytest.raises(ValueError, match="category"):
        make_object("window", 0)


@pytest.mark.parametrize("category", CATEGORIES)
def test_objects_are_labelled_and_varied(category):
    objs = [make_object(category, i) for i in (*TRAIN_IDS, *TEST_IDS)]
    for o in objs:
        assert set(o.parts.values()) <= set(PART_CLASSES)
        assert o.target_part in o.parts.values()
        assert o.grasp_site == "grasp" and o.spec.site("grasp") is not None
        assert o.spec.joint(o.joint) is not None and o.target > 0
    damping = {round(o.params["damping"], 4) for o in objs}
    friction = {round(o.params["friction"], 4) for o in objs}
    assert len(damping) > 10 and len(friction) > 10
    if category in ("door", "drawer"):
        assert {o.params["handle_type"] for o in objs} == {"bar", "knob", "u"}
    if category == "door":
        assert {o.params["hinge"] for o in objs} == {"left", "right"}
        assert {"handle", "door", "cabinet"} <= {p for o in objs for p in o.parts.values()}
    if category == "drawer":
        assert {o.params["n_drawers"] for o in objs} == {1, 2, 3}
    if category == "valve":
        assert {o.params["valve_type"] for o in objs} == {"wheel", "lever"}
        assert {"switchlink", "fixlink"} == {p for o in objs for p in o.parts.values()}

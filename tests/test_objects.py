from dataclasses import replace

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


def _rounded(x):
    if isinstance(x, dict):
        return {k: _rounded(v) for k, v in sorted(x.items())}
    if isinstance(x, (list, tuple)):
        return [_rounded(v) for v in x]
    return round(float(x), 9) if isinstance(x, (float, np.floating)) else x


# The train and test instances that every committed result was measured on: a digest of
# their drawn parameters (the wide ranges added later must leave them as they were).
BASE_DIGESTS = {"door": "f947e708c9c08ead", "drawer": "a4c6c25958250d3f", "valve": "a2fbadb961031983"}


@pytest.mark.parametrize("category", CATEGORIES)
def test_base_instances_are_what_the_results_were_measured_on(category):
    import hashlib
    import json

    rows = []
    for i in (*TRAIN_IDS, *TEST_IDS):
        o = make_object(category, i)
        params = {k: v for k, v in o.params.items() if k != "standoff"}  # recorded since, always 6 cm
        rows.append(json.dumps(_rounded([o.target, list(o.init_range), params])))
    assert hashlib.sha256("\n".join(rows).encode()).hexdigest()[:16] == BASE_DIGESTS[category]


# Digests of the first 30 sampled ids of the wide family (names, parameters and compiled geoms),
# taken before the 'wider' family was added: the committed wide-validation figures stay reproducible.
WIDE_DIGESTS = {"door": "149511418f5b7adf", "drawer": "b44faf4b5d55b664", "valve": "58d005b4047ac49a"}


@pytest.mark.parametrize("category", CATEGORIES)
def test_wide_instances_are_what_the_results_were_measured_on(category):
    import hashlib
    import json

    rows = []
    for i in range(1_000_000, 1_000_030):
        o = make_object(category, i, family="wide")
        m = o.spec.compile()
        geo = np.round(np.concatenate([m.geom_size.ravel(), m.geom_pos.ravel(), m.geom_type.ravel()]), 6).tolist()
        rows.append(json.dumps(_rounded([o.name, o.target, list(o.init_range), o.params, geo])))
    assert hashlib.sha256("\n".join(rows).encode()).hexdigest()[:16] == WIDE_DIGESTS[category]


def test_wider_drawers_have_the_fronts_the_wide_ones_lack():
    import mujoco

    rng = np.random.default_rng(0)
    drawers = [make_object("drawer", draw_instance("sample-wider", rng), family="wider") for _ in range(80)]
    assert all(o.name.startswith("drawer-wider-") for o in drawers)
    bars = [o for o in drawers if o.params["handle_type"] == "bar"]
    assert {o.params["square"] for o in bars} == {True, False} and {o.params["posts"] for o in bars} == {True, False}
    bare = [o for o in drawers if o.params["bare"]]
    assert 0 < len(bare) < len(drawers)
    for o in bare:  # the target's front panel and its handle, nothing else; the command says 1 of 1
        assert "cabinet" not in o.parts.values() and o.spec.compile().njnt == 1
        assert (o.params["n_drawers"], o.params["target_index"]) == (1, 0)
    for o in bars:
        m = o.spec.compile()
        handle = [g for g in range(m.ngeom) if o.parts.get(m.geom(g).name) == "handle"]
        boxes = [g for g in handle if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX]
        assert bool(boxes) == o.params["square"]
        # a drawer of n fronts has n bars, each the bar alone or the bar on two posts
        assert len(handle) == (1 if o.params["bare"] else o.params["n_drawers"]) * (3 if o.params["posts"] else 1)
    with pytest.raises(ValueError, match="unknown object family 'widest'"):
        make_object("drawer", 1_000_000, family="widest")


def test_wider_doors_have_levers_and_stiff_hinges():
    """ADROIT's door (a hub post, its bar hanging from the tip, a 2 N m hinge) is what the wider
    doors add: levers both ways, the grasp site on the bar and clear of the hub for the pads."""
    import mujoco

    from csac_arm.envs.objects.handles import PAD_HALF

    rng = np.random.default_rng(0)
    doors = [make_object("door", draw_instance("sample-wider", rng), family="wider") for _ in range(80)]
    levers = [o for o in doors if o.params["handle_type"] == "lever"]
    assert 10 < len(levers) < 40 and {o.params["handle_vertical"] for o in levers} == {True, False}
    assert 10 < sum(o.params["friction"] > 0.6 for o in doors) < 40
    for o in levers:
        m = o.spec.compile()
        d = mujoco.MjData(m)
        mujoco.mj_forward(m, d)
        hub, bar = [g for g in range(m.ngeom) if o.parts.get(m.geom(g).name) == "handle"]
        assert (m.geom_type[hub], m.geom_type[bar]) == (mujoco.mjtGeom.mjGEOM_CYLINDER, mujoco.mjtGeom.mjGEOM_CAPSULE)
        site = d.site_xpos[m.site("grasp").id]
        axis = d.geom_xmat[bar].reshape(3, 3)[:, 2]
        rel = site - d.geom_xpos[bar]
        assert np.linalg.norm(rel - (rel @ axis) * axis) < 1e-6  # on the bar's axis
        assert abs(rel @ axis) <= m.geom_size[bar, 1] - PAD_HALF[1] + 1e-9  # the pads stay on the bar
        hub_axis = d.geom_xmat[hub].reshape(3, 3)[:, 2]
        to_hub = site - d.geom_xpos[hub]
        assert np.linalg.norm(to_hub - (to_hub @ hub_axis) * hub_axis) >= m.geom_size[hub, 0] + PAD_HALF[1]
    base_doors = [make_object("door", i) for i in range(40)]
    assert all(o.params["handle_type"] != "lever" and o.params["friction"] <= 0.3 for o in base_doors)


def test_wider_low_doors_hold_their_handles_lower_and_nothing_else_changes():
    # ADROIT's door's grasp site is 15 cm above the table: the wider-low doors draw handle heights
    # down to 12 cm; their drawers and valves are the wider ones (the same ranges, a stream of their own).
    from csac_arm.envs.objects.door import RANGES

    low, wider = RANGES["wider-low"], RANGES["wider"]
    assert (low.min_handle_z, low.h_frac[0]) == (0.12, 0.05) and (wider.min_handle_z, wider.h_frac[0]) == (0.15, 0.25)
    assert replace(low, h_frac=wider.h_frac, min_handle_z=wider.min_handle_z) == wider
    heights = {f: [] for f in ("wider", "wider-low")}
    for f in heights:
        for i in range(1_000_000, 1_000_120):
            o = make_object("door", i, family=f)
            m = o.spec.compile()
            heights[f].append(m.site_pos[m.site("grasp").id][2])
    assert np.mean(np.array(heights["wider-low"]) < 0.2) > 2 * np.mean(np.array(heights["wider"]) < 0.2)
    assert make_object("drawer", 1_000_000, family="wider-low").name == "drawer-wider-low-1000000"


def test_wide_objects_reach_past_the_base_ranges_and_keep_their_own_names():
    from csac_arm.envs.objects.handles import PAD_CLEARANCE, STANDOFF

    rng = np.random.default_rng(0)
    ids = [draw_instance("sample-wide", rng) for _ in range(60)]
    doors = [make_object("door", i, family="wide") for i in ids]
    drawers = [make_object("drawer", i, family="wide") for i in ids]
    assert doors[0].name == f"door-wide-{ids[0]}" != make_object("door", ids[0]).name  # scene cache keys differ
    standoffs = [o.params["standoff"] for o in doors + drawers]
    assert min(standoffs) < 0.03 and max(standoffs) > STANDOFF
    assert min(o.target for o in doors) < 0.75 and not all(o.params["handle_vertical"] for o in doors)
    assert min(o.params["damping"] for o in drawers) < 1.0 and max(o.params["width"] for o in drawers) > 0.52
    assert {o.params["handle_type"] for o in drawers} == {"bar", "knob", "u"}
    # a handle nearer its face than PAD_CLEARANCE (4.5 cm) is grasped near the pads' tips
    close = min(drawers, key=lambda o: o.params["standoff"])
    site_x = close.spec.site("grasp").pos[0]
    face_x = close.params["handle_pos"][0] + close.params["standoff"]
    assert face_x - site_x == pytest.approx(PAD_CLEARANCE)
    for o in doors + drawers:
        assert o.spec.compile() is not None


def test_wide_close_handles_are_close_half_the_time():
    rng = np.random.default_rng(0)
    ids = [draw_instance("sample-wide-close", rng) for _ in range(100)]
    close = [make_object("drawer", i, family="wide-close") for i in ids]
    wide = [make_object("drawer", i, family="wide") for i in ids]
    assert close[0].name == f"drawer-wide-close-{ids[0]}"

    def share(objs):
        return np.mean([o.params["standoff"] <= 0.025 for o in objs if o.params["handle_type"] != "knob"])

    assert share(close) > 0.4 and share(wide) < 0.3
    assert all(0.012 <= o.params["standoff"] <= 0.075 for o in close)

"""A user's own object: MJCF + part map + joint, loaded and run through a task env."""

import json
from pathlib import Path

import numpy as np
import pytest

from csac_arm.envs import OpenDoorEnv
from csac_arm.envs.objects import PART_ID, load_custom_object
from csac_arm.envs.oracle import ScriptedOracle
from csac_arm.rl.rollout import run_episode

MJCF = """
<mujoco model="flap">
  <compiler angle="radian"/>
  <worldbody>
    <body name="base">
      <geom name="frame" type="box" size="0.18 0.22 0.2" pos="0.2 0 0.2" rgba="0.4 0.4 0.6 1"/>
      <body name="panel" pos="-0.01 0.2 0">
        <joint name="flap_hinge" type="hinge" axis="0 0 -1" range="0 1.8" damping="0.2"/>
        <geom name="panel_geom" type="box" size="0.01 0.2 0.19" pos="0 -0.2 0.2" rgba="0.8 0.7 0.3 1" mass="1"/>
        <body name="grip">
          <geom name="post_a" type="cylinder" size="0.007" fromto="-0.01 -0.34 0.25 -0.07 -0.34 0.25"/>
          <geom name="post_b" type="cylinder" size="0.007" fromto="-0.01 -0.34 0.35 -0.07 -0.34 0.35"/>
          <geom name="bar" type="cylinder" size="0.011" fromto="-0.07 -0.34 0.24 -0.07 -0.34 0.36"/>
          <site name="my_grasp" pos="-0.07 -0.34 0.3" quat="0.5 0.5 0.5 0.5"/>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
"""


def write_object(tmp_path, **overrides):
    (tmp_path / "flap.xml").write_text(MJCF)
    desc = dict(mjcf="flap.xml", joint="flap_hinge", target=0.9, parts={"base": "cabinet", "panel_geom": "door",
                                                                           "grip": "handle"}, grasp_site="my_grasp")
    desc.update(overrides)
    (tmp_path / "flap.json").write_text(json.dumps(desc))
    return tmp_path / "flap.json"


def test_custom_object_runs_in_env(tmp_path):
    obj = load_custom_object(write_object(tmp_path))
    assert obj.parts == {"frame": "cabinet", "panel_geom": "door", "post_a": "handle", "post_b": "handle",
                         "bar": "handle"}
    env = OpenDoorEnv(objects=[obj], obs_mode="rgbd")
    obs, info = env.reset(seed=0)
    assert info["object"] == "custom:flap"
    labels = env.scene.geom_part[env.scene.target_geoms]
    assert set(labels.tolist()) == {PART_ID["handle"]}
    for _ in range(3):
        obs, r, term, trunc, info = env.step(np.zeros(8))
        assert env.observation_space.contains(obs)
    assert 0.0 <= info["progress"] < 0.2


def test_oracle_opens_custom_object(tmp_path):
    env = OpenDoorEnv(objects=[load_custom_object(write_object(tmp_path))], split="test")
    results = [run_episode(env, ScriptedOracle(), seed=s) for s in range(3)]
    assert sum(r.success for r in results) >= 2, results


@pytest.mark.parametrize("override, message", [
    (dict(joint="nope"), "joint 'nope' not found"),
    (dict(parts={"base": "lid"}), "unknown part class 'lid'"),
    (dict(parts={"ghost": "handle"}), "neither bodies nor geoms"),
    (dict(grasp_site="nowhere"), "grasp_site 'nowhere' not found"),
    (dict(mjcf="missing.xml"), "does not exist"),
    (dict(colour="red"), "unknown field"),
])
def test_custom_object_errors(tmp_path, override, message):
    with pytest.raises((ValueError, FileNotFoundError), match=message):
        load_custom_object(write_object(tmp_path, **override))


def test_custom_object_missing_field(tmp_path):
    path = write_object(tmp_path)
    desc = json.loads(path.read_text())
    del desc["target"]
    path.write_text(json.dumps(desc))
    with pytest.raises(ValueError, match="missing field"):
        load_custom_object(path)


@pytest.mark.parametrize("override, message", [
    (dict(target=0.0), "target must be non-zero"),
    (dict(target=2.5), r"cannot be reached inside the joint's range \[0.0, 1.8\]"),
    (dict(init_range=[-0.5, 0.0]), "init_range .* outside the joint's range"),
    (dict(init_range=[0.3, 0.1]), "low <= high"),
    (dict(target_part="knob"), "unknown target_part"),
])
def test_descriptions_that_cannot_succeed_are_refused(tmp_path, override, message):
    with pytest.raises(ValueError, match=message):
        load_custom_object(write_object(tmp_path, **override))


def test_negative_opening_joint_gets_a_hint(tmp_path):
    (tmp_path / "neg.xml").write_text(MJCF.replace('range="0 1.8"', 'range="-1.8 0"'))
    with pytest.raises(ValueError, match="opens towards negative q: use a negative target"):
        load_custom_object(write_object(tmp_path, mjcf="neg.xml"))
    obj = load_custom_object(write_object(tmp_path, mjcf="neg.xml", target=-0.9, init_range=[-0.05, 0.0]))
    # presented as opening towards positive q: axis reversed, target and init_range negated
    assert obj.target == 0.9 and obj.init_range == (0.0, 0.05) and obj.params["flipped"]
    env = OpenDoorEnv(objects=[obj])
    env.reset(seed=0)
    m = env.scene.model
    assert m.jnt_range[env.scene.obj_joint].tolist() == [0.0, 1.8]
    assert m.jnt_axis[env.scene.obj_joint].tolist() == [0.0, 0.0, 1.0]  # the file's 0 0 -1, reversed


def test_grasp_site_pointing_out_of_the_part_is_refused(tmp_path):
    (tmp_path / "out.xml").write_text(MJCF.replace('quat="0.5 0.5 0.5 0.5"', 'quat="-0.5 0.5 0.5 -0.5"'))
    with pytest.raises(ValueError, match="z axis pointing out of the part"):
        load_custom_object(write_object(tmp_path, mjcf="out.xml"))


def test_third_party_conventions_load_as_they_are(tmp_path):
    src = (MJCF.replace('<geom name="post_a"', '<geom').replace('<geom name="post_b"', '<geom')
           .replace('<body name="base">', '<body name="base" pos="0.05 0 0.02">')
           .replace('</body>\n      </body>', '<geom type="box" size="0.05 0.05 0.05" pos="-0.2 -0.34 0.3" contype="0" '
                    'conaffinity="0" group="2"/>\n        </body>\n      </body>', 1))
    (tmp_path / "third.xml").write_text(src)
    obj = load_custom_object(write_object(tmp_path, mjcf="third.xml"))
    assert {"grip_geom0", "grip_geom1", "bar"} <= set(obj.parts)  # unnamed geoms named by body
    env = OpenDoorEnv(objects=[obj])
    env.reset(seed=0)
    m = env.scene.model
    visual = [g for g in range(m.ngeom) if m.geom_group[g] == 2 and m.geom_contype[g] == 0 and m.geom_conaffinity[g] == 0]
    assert len(visual) == 1, "the source's visual-only geom must stay non-colliding"
    # the root's own offset is kept: the object sits 2 cm above the table placement
    assert env.data.xpos[env.scene.root_body][2] == pytest.approx(0.02, abs=1e-6)


def test_two_objects_of_one_file_get_their_own_scenes(tmp_path):
    two = MJCF.replace('<body name="grip">', '<body name="grip">').replace(
        '</body>\n    </body>\n  </worldbody>',
        '</body>\n      <body name="flap2" pos="-0.01 -0.2 0"><joint name="flap2_hinge" type="hinge" axis="0 0 1" '
        'range="0 1.8"/><geom name="panel2" type="box" size="0.01 0.2 0.19" pos="0 0.2 0.2" mass="1"/></body>\n'
        '    </body>\n  </worldbody>')
    (tmp_path / "two.xml").write_text(two)
    # The two panels occupy the same space (a fixture, not a cabinet): without self_collision
    # off that is refused (test_overlapping_parts_are_named).
    a = load_custom_object(write_object(tmp_path, mjcf="two.xml", self_collision=False))
    b = load_custom_object(write_object(tmp_path, mjcf="two.xml", joint="flap2_hinge", grasp_site=None,
                                        parts={"base": "cabinet", "panel2": "door"}, target_part="door",
                                        self_collision=False))
    assert a.name == b.name and a.scene_key != b.scene_key
    env = OpenDoorEnv(objects=[a, b])
    env.reset(seed=0, options=dict(object_index=0))
    joint_a = env.scene.obj_joint
    env.reset(seed=0, options=dict(object_index=1))
    assert env.scene.obj_joint != joint_a and env.scene.obj.joint == "flap2_hinge"


def test_turn_task_without_grasp_site_reaches_its_switchlink(tmp_path):
    obj = load_custom_object(write_object(tmp_path, grasp_site=None, relative_target=True, target=0.9,
                                          parts={"base": "cabinet", "panel_geom": "door", "grip": "switchlink"}))
    assert obj.target_part == "switchlink"
    env = OpenDoorEnv(objects=[obj])
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.zeros(8))
    assert set(env.scene.geom_part[env.scene.target_geoms].tolist()) == {PART_ID["switchlink"]}
    assert np.isfinite(info["progress"])


def test_cli_takes_custom_objects(tmp_path, capsys):
    from csac_arm.cli import main

    desc = str(write_object(tmp_path))
    assert main(["oracle", "--task", "open-door", "--object", desc, "--episodes", "1",
                 "--json", str(tmp_path / "o.json")]) == 0
    assert json.loads((tmp_path / "o.json").read_text())["rows"][0]["object"] == "custom:flap"
    run = tmp_path / "run"
    assert main(["train", "--task", "open-door", "--object", desc, "--steps", "40", "--start-steps", "10",
                 "--update-after", "10", "--eval-every", "0", "--out", str(run)]) == 0
    assert json.loads((run / "config.json").read_text())["config"]["objects"] == [desc]
    assert main(["evaluate", str(run), "--object", desc, "--episodes", "1", "--json", str(tmp_path / "e.json")]) == 0
    ev = json.loads((tmp_path / "e.json").read_text())
    assert ev["objects"] == [desc] and ev["episodes"][0]["object"] == "custom:flap"
    assert main(["demo", "--object", desc, "--episodes", "1", "--out", str(tmp_path / "demo")]) == 2  # needs --task
    assert "one task" in capsys.readouterr().err


def test_oracle_opens_a_flipped_joint(tmp_path):
    (tmp_path / "neg.xml").write_text(MJCF.replace('axis="0 0 -1" range="0 1.8"', 'axis="0 0 1" range="-1.8 0"'))
    env = OpenDoorEnv(objects=[load_custom_object(write_object(tmp_path, mjcf="neg.xml", target=-0.9))], split="test")
    results = [run_episode(env, ScriptedOracle(), seed=s) for s in range(3)]
    assert sum(r.success for r in results) >= 2, results


def test_grasp_site_closing_axis_takes_one_sign(tmp_path):
    """x (the fingers' closing axis) of the procedural sites is +y or +z of the object
    frame; a site given with the other sign is turned about its z axis at load."""
    (tmp_path / "sign.xml").write_text(MJCF.replace('quat="0.5 0.5 0.5 0.5"', 'quat="0.5 -0.5 0.5 -0.5"'))  # x = -y
    for name in ("flap.xml", "sign.xml"):
        obj = load_custom_object(write_object(tmp_path, mjcf=name))
        env = OpenDoorEnv(objects=[obj])
        env.reset(seed=0)
        rot = env.data.site_xmat[env.scene.grasp_site].reshape(3, 3)
        root = env.data.xmat[env.scene.root_body].reshape(3, 3)
        x, z = root.T @ rot[:, 0], root.T @ rot[:, 2]
        assert x[1] == pytest.approx(1.0, abs=1e-6) and z[0] == pytest.approx(1.0, abs=1e-6), (name, x, z)
    assert obj.params.get("site_flipped")


STOP = '<body name="stop"><geom name="stop_geom" type="box" size="0.02 0.02 0.1" pos="{x} {y} 0.2"/></body>'


def _with_stop(tmp_path, x, y, **overrides):
    path = write_object(tmp_path, **overrides)
    (tmp_path / "flap.xml").write_text(MJCF.replace('<body name="panel"', STOP.format(x=x, y=y) + '<body name="panel"'))
    return path


@pytest.mark.parametrize("self_collision", [True, False])
def test_object_parts_collide_with_each_other(tmp_path, self_collision):
    """Issue 14 item 9: a static part beside the panel's swing stops it (a contact appears
    as the panel sweeps through it) unless self_collision is off; parent-child pairs (the
    panel and its frame) never collide."""
    import mujoco

    obj = load_custom_object(_with_stop(tmp_path, -0.262, 0.038, self_collision=self_collision))
    assert obj.params["self_collision"] is self_collision
    m = obj.spec.copy().compile()
    d = mujoco.MjData(m)
    gid = lambda n: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, n)  # noqa: E731
    pair, parent_pair = {gid("panel_geom"), gid("stop_geom")}, {gid("panel_geom"), gid("frame")}
    hits, parent_hits = [], []
    for q in np.linspace(0.0, 1.8, 37):
        d.qpos[0] = q
        mujoco.mj_forward(m, d)
        found = [set(c.geom.tolist()) for c in d.contact[: d.ncon]]
        hits.append(pair in found)
        parent_hits.append(parent_pair in found)
    assert any(hits) is self_collision
    assert not any(parent_hits)


def test_overlapping_parts_are_named(tmp_path):
    with pytest.raises(ValueError, match="overlap.*panel_geom.*stop_geom|overlap.*stop_geom.*panel_geom"):
        load_custom_object(_with_stop(tmp_path, -0.01, 0.0))
    load_custom_object(_with_stop(tmp_path, -0.01, 0.0, self_collision=False))  # the user's way out


def test_suite_conventions_set_in_the_description_not_the_mjcf(tmp_path):
    # the angle unit (a file without <compiler angle="radian"/> is read in degrees, as MuJoCo does)
    (tmp_path / "flap.xml").write_text(MJCF.replace('<compiler angle="radian"/>', ""))
    desc = dict(mjcf="flap.xml", joint="flap_hinge", target=0.9, parts={"grip": "handle"}, grasp_site="my_grasp")
    (tmp_path / "deg.json").write_text(json.dumps(desc))
    with pytest.raises(ValueError, match="cannot be reached"):
        load_custom_object(tmp_path / "deg.json")  # range "0 1.8" read as degrees
    base = load_custom_object(tmp_path / "deg.json", angle="radian")
    # a grasp frame given in the JSON is the same site as the MJCF's (quat 0.5 0.5 0.5 0.5: x = +y, z = +x)
    frame = dict(body="grip", pos=[-0.07, -0.34, 0.3], zaxis=[1, 0, 0], xaxis=[0, 1, 0])
    framed = load_custom_object(tmp_path / "deg.json", angle="radian", grasp_site=frame)
    # and a placement moves the whole object on the table
    placed = load_custom_object(tmp_path / "deg.json", angle="radian", placement={"pos": [0, 0, 0.1],
                                                                                  "euler": [0, 0, 90]})
    poses = []
    for obj in (base, framed, placed):
        env = OpenDoorEnv(objects=[obj], split="test")
        env.reset(seed=4)
        s = env.scene.grasp_site
        poses.append((env.target_point(), env.data.site_xmat[s].reshape(3, 3).copy(),
                      env.data.xpos[env.scene.root_body].copy()))
    np.testing.assert_allclose(poses[1][0], poses[0][0], atol=1e-9)
    np.testing.assert_allclose(poses[1][1], poses[0][1], atol=1e-9)
    assert poses[2][0][2] == pytest.approx(poses[0][0][2] + 0.1)
    assert not np.allclose(poses[2][1], poses[0][1])  # turned by 90 degrees about z
    with pytest.raises(ValueError, match="grasp_site as an object"):
        load_custom_object(tmp_path / "deg.json", angle="radian", grasp_site=dict(body="grip", pos=[0, 0, 0]))
    with pytest.raises(ValueError, match="placement"):
        load_custom_object(tmp_path / "deg.json", angle="radian", placement={"yaw": 90})
    with pytest.raises(ValueError, match="angle"):
        load_custom_object(tmp_path / "deg.json", angle="rad")


def test_a_body_whose_content_and_classes_are_included_files_loads(tmp_path):
    # ROBEL's stations: a licence comment before each file's XML declaration (MuJoCo reads
    # it, a strict XML parser does not), the object's whole body in a file included inside
    # a body of the scene, its default classes in a file included at the top; beside them
    # an include of a file that is not there, and a robot's file whose mesh is not there.
    body = MJCF.split("<worldbody>")[1].split("</worldbody>")[0].replace('<body name="base">',
                                                                           '<body name="base" childclass="obj">')
    header = "<!-- licence -->\n<?xml version=\"1.0\"?>\n"
    (tmp_path / "parts").mkdir()
    (tmp_path / "parts" / "classes.xml").write_text(
        header + '<mujocoinclude><compiler angle="radian"/><default><default class="obj">'
        '<geom rgba="0.2 0.6 0.3 1"/></default></default></mujocoinclude>')
    (tmp_path / "parts" / "flap_body.xml").write_text(header + f"<mujocoinclude>{body}</mujocoinclude>")
    (tmp_path / "parts" / "hand.xml").write_text(
        '<mujocoinclude><asset><mesh name="palm" file="palm_not_shipped.stl"/></asset></mujocoinclude>')
    (tmp_path / "station.xml").write_text(
        header + '<mujoco model="station"><include file="their_robot.xml"/><include file="parts/classes.xml"/>'
        '<include file="parts/hand.xml"/><worldbody><body name="hand"><geom type="mesh" mesh="palm"/></body>'
        '<body name="holder"><include file="parts/flap_body.xml"/></body></worldbody></mujoco>')
    obj = load_custom_object(write_object(tmp_path, mjcf="station.xml", body="holder"))
    assert obj.parts["bar"] == "handle" and obj.parts["frame"] == "cabinet"
    env = OpenDoorEnv(objects=[obj], split="test")
    env.reset(seed=0)
    results = [run_episode(env, ScriptedOracle(), seed=s) for s in range(3)]
    assert sum(r.success for r in results) >= 2, results
    (tmp_path / "parts" / "flap_body.xml").write_text(
        header + '<mujocoinclude><include file="parts/flap_body.xml"/></mujocoinclude>')
    with pytest.raises(ValueError, match="nested deeper"):
        load_custom_object(write_object(tmp_path, mjcf="station.xml", body="holder"))


def test_one_body_of_another_suites_scene_loads_alone(tmp_path):
    # A scene as other suites ship it: the robot's include (absent here), a mocap target,
    # a sensor and a keyframe around the object, whose joint has no name.
    scene = (MJCF.replace('<compiler angle="radian"/>', '<include file="their_robot.xml"/>\n  <compiler angle="radian"/>')
             .replace('<joint name="flap_hinge" ', '<joint ')
             .replace("</worldbody>", '  <body mocap="true" name="target"><geom type="sphere" size="0.02" '
                      'contype="0" conaffinity="0"/></body>\n  </worldbody>\n  <sensor><framepos name="p" '
                      'objtype="body" objname="target"/></sensor>\n  <keyframe><key qpos="0 0 0 0 0"/></keyframe>'))
    (tmp_path / "scene.xml").write_text(scene)
    with pytest.raises(ValueError, match='(?s)their_robot.xml.*"body": NAME'):
        load_custom_object(write_object(tmp_path, mjcf="scene.xml", joint="panel_joint0"))
    with pytest.raises(ValueError, match="body 'cabinet' not found.*'base'"):
        load_custom_object(write_object(tmp_path, mjcf="scene.xml", body="cabinet", joint="panel_joint0"))
    with pytest.raises(ValueError, match="joint 'flap_hinge' not found.*panel_joint0"):
        load_custom_object(write_object(tmp_path, mjcf="scene.xml", body="base"))
    obj = load_custom_object(write_object(tmp_path, mjcf="scene.xml", body="base", joint="panel_joint0"))
    env = OpenDoorEnv(objects=[obj], split="test")
    env.reset(seed=0)
    assert env.scene.model.nmocap == 0 and env.scene.model.nsensor == 0  # the mocap target and its sensor are gone
    results = [run_episode(env, ScriptedOracle(), seed=s) for s in range(3)]
    assert sum(r.success for r in results) >= 2, results


LATCHED = MJCF.replace('<body name="grip">', '<body name="grip">\n          <joint name="grip_turn" type="hinge" '
                       'axis="0 1 0" pos="-0.04 -0.34 0.3" range="-1 1"/>')


@pytest.mark.parametrize("turn", [0.0, 0.6])
def test_fixed_joints_hold_a_latch_where_the_joint_would(tmp_path, turn):
    """A source's other joint (a latch) held at a position: the joint is gone and its body
    sits where MuJoCo's own kinematics put it with the joint at that position."""
    import mujoco

    (tmp_path / "latched.xml").write_text(LATCHED)
    obj = load_custom_object(write_object(tmp_path, mjcf="latched.xml", fixed_joints={"grip_turn": turn}))
    env = OpenDoorEnv(objects=[obj])
    env.reset(seed=0)
    m, d = env.scene.model, env.data
    assert mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "object/grip_turn") == -1
    ref = mujoco.MjModel.from_xml_string(LATCHED)
    rd = mujoco.MjData(ref)
    rd.qpos[ref.joint("grip_turn").qposadr[0]] = turn
    rd.qpos[ref.joint("flap_hinge").qposadr[0]] = d.qpos[m.jnt_qposadr[env.scene.obj_joint]]
    mujoco.mj_kinematics(ref, rd)

    def in_root(model, data, root, grip):
        r = data.xmat[root].reshape(3, 3)
        b = model.body(grip).id
        return r.T @ (data.xpos[b] - data.xpos[root]), r.T @ data.xmat[b].reshape(3, 3)

    (p, rot), (p_ref, rot_ref) = in_root(m, d, env.scene.root_body, "object/grip"), \
        in_root(ref, rd, ref.body("base").id, "grip")
    np.testing.assert_allclose(p, p_ref, atol=1e-9)
    np.testing.assert_allclose(rot, rot_ref, atol=1e-9)


@pytest.mark.parametrize("fixed, message", [
    ({"nope": 0.1}, "fixed_joints names 'nope', not a joint"),
    ({"flap_hinge": 0.1}, "the joint to operate"),
    ({"grip_turn": 2.0}, r"outside the joint's range \[-1.0, 1.0\]"),
    ({"grip_turn": "open"}, "must be a number"),
    ([0.1], "fixed_joints must be"),
])
def test_fixed_joints_errors_name_the_problem(tmp_path, fixed, message):
    (tmp_path / "latched.xml").write_text(LATCHED)
    with pytest.raises(ValueError, match=message):
        load_custom_object(write_object(tmp_path, mjcf="latched.xml", fixed_joints=fixed))


FOREIGN = sorted((Path(__file__).parents[1] / "examples" / "foreign").glob("*.json"))


@pytest.mark.parametrize("description", FOREIGN, ids=[p.stem for p in FOREIGN])
def test_foreign_descriptions_load_with_a_plannable_grasp(description):
    """examples/foreign's descriptions load from the suites' own files, unedited, and give
    the oracle a grasp site (skipped where ``fetch.sh`` has not fetched the files)."""
    mjcf = description.parent / json.loads(description.read_text())["mjcf"]
    if not mjcf.is_file():
        pytest.skip(f"{mjcf} not fetched (bash examples/foreign/fetch.sh)")
    obj = load_custom_object(description)
    assert obj.grasp_site is not None and obj.target > 0
    assert "handle" in obj.parts.values() or "switchlink" in obj.parts.values()


def test_grasp_depths_of_a_part_map_without_the_target_class(tmp_path):
    """Observation version 3 on a custom object: the bar's near surface and the panel behind it.
    Labelled without any 'handle' geom, the whole moving part is the target, and the face
    behind the grasp point is then the fixed frame, never the part itself (which read as a
    face 0 cm behind its own bar)."""
    labelled = OpenDoorEnv(objects=[load_custom_object(write_object(tmp_path))], obs_version=3)
    obs, _ = labelled.reset(seed=0)
    np.testing.assert_allclose(obs["task"][19:], [-0.011, 0.06], atol=1e-3)  # the bar's radius; the panel
    unlabelled = load_custom_object(write_object(tmp_path, parts={"base": "cabinet", "panel_geom": "door",
                                                                 "grip": "door"}))
    env = OpenDoorEnv(objects=[unlabelled], obs_version=3)
    obs, _ = env.reset(seed=0)
    assert not set(env.scene.face_geoms.tolist()) & set(env.scene.target_geoms.tolist())
    np.testing.assert_allclose(obs["task"][19:], [-0.011, 0.10], atol=1e-3)  # the bar; the frame behind the panel

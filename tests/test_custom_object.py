"""A user's own object: MJCF + part map + joint, loaded and run through a task env."""

import json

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

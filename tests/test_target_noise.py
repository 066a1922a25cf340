"""TrainConfig.target_noise: a state teacher trained on the camera route's kind of error. The
bias must be one per episode, grow with the distance, keep the tool-to-target vector
consistent with the moved target, and reach the trainer's envs only."""

import numpy as np
import pytest

from csac_arm.envs import make_env
from csac_arm.rl.config import TrainConfig, train_config_from_dict
from csac_arm.rl.target_noise import FAR_M, TargetNoise, noisy_task


def test_noisy_task_moves_the_target_and_its_relative_vector_together():
    task = np.arange(19, dtype=np.float32) / 10
    tcp = task[0:3] - np.array([0.0, 0.0, FAR_M], np.float32)  # the target 30 cm from the tool
    task[16:19] = task[0:3] - tcp
    bias = np.array([0.01, -0.02, 0.0])
    out = noisy_task(task, tcp, bias)
    np.testing.assert_allclose(out[0:3], task[0:3] + 2 * bias, atol=1e-6)  # doubled at FAR_M
    np.testing.assert_allclose(out[16:19], out[0:3] - tcp, atol=1e-6)
    np.testing.assert_array_equal(out[3:16], task[3:16])
    near = noisy_task(task, task[0:3], bias)  # at the handle: the bias itself
    np.testing.assert_allclose(near[0:3], task[0:3] + bias, atol=1e-6)


def test_target_noise_is_one_bias_per_episode():
    env = TargetNoise(make_env("open-drawer", obs_mode="state"), std=0.02, seed=0)
    true = env.unwrapped
    biases = []
    for ep in range(2):
        obs, _ = env.reset(seed=ep)
        seen = []
        for _ in range(3):
            d = np.linalg.norm(true.target_point() - true.data.site_xpos[true.scene.tcp_site])
            seen.append((obs["task"][0:3] - true.target_point()) / (1 + d / FAR_M))
            obs, *_ = env.step(np.zeros(env.action_space.shape))
        np.testing.assert_allclose(seen[0], seen[1], atol=1e-5), np.testing.assert_allclose(seen[0], seen[2], atol=1e-5)
        biases.append(seen[0])
    assert np.linalg.norm(biases[0] - biases[1]) > 1e-4 and np.linalg.norm(biases[0]) > 1e-4


def test_target_noise_needs_a_state_observation_and_reaches_the_trainer(tmp_path):
    with pytest.raises(ValueError, match="target_noise.*obs 'state'"):
        TrainConfig(task="open-drawer", obs="points-gt", target_noise=0.01)
    with pytest.raises(ValueError, match="target_noise"):
        TrainConfig(task="open-drawer", target_noise=-0.01)
    assert train_config_from_dict({"task": "open-drawer"}, saved=True).target_noise == 0.0
    from csac_arm.rl.trainer import Trainer

    t = Trainer(TrainConfig(task="open-drawer", steps=10, eval_every=5, target_noise=0.01), tmp_path, progress=False)
    assert all(isinstance(e, TargetNoise) for e in t.envs) and isinstance(t.eval_env, TargetNoise)


def test_target_noise_resumes_its_biases_and_repeats_them_in_every_evaluation(tmp_path):
    from csac_arm.rl.trainer import Trainer

    cfg = TrainConfig(task="open-drawer", steps=400, eval_every=0, checkpoint_every=100, start_steps=400,
                      update_after=400, target_noise=0.01)
    t = Trainer(cfg, tmp_path, progress=False)
    t.train(stop_after=150)  # past a checkpoint: the run saves at its episode end
    t.save()
    state = t.envs[0].rng.bit_generator.state
    again = Trainer(cfg, tmp_path, progress=False)
    assert again.envs[0].rng.bit_generator.state == state  # the next episode's bias as if never stopped

    ev = TargetNoise(make_env("open-drawer", obs_mode="state"), std=0.01, seed=0)
    ev.reseed(7), ev.reset(seed=0)
    first = ev.bias.copy()
    ev.reset(seed=1)
    assert not np.allclose(ev.bias, first)
    ev.reseed(7), ev.reset(seed=0)
    np.testing.assert_array_equal(ev.bias, first)

import sys
import gymnasium as gym
import numpy as np
from gymnasium import spaces
import csac_arm.rl.dagger as dg
from csac_arm.rl.config import TrainConfig
from csac_arm.rl.env_factory import make_env_for

class Rel(gym.ObservationWrapper):
    def __init__(self, env):
        super().__init__(env)
        self.observation_space = spaces.Dict({**env.observation_space.spaces, "rel": spaces.Box(-20, 20, (15,), np.float32)})
    def observation(self, obs):
        e = self.env.unwrapped; sc, d = e.scene, e.data
        p, R = d.site_xpos[sc.tcp_site], d.site_xmat[sc.tcp_site].reshape(3, 3)
        g = d.site_xmat[sc.grasp_site].reshape(3, 3)
        rel = np.concatenate([R.T @ (e.target_point() - p), R.T @ (d.xanchor[sc.obj_joint] - p), R.T @ d.xaxis[sc.obj_joint],
                              (R.T @ g)[:, :2].T.reshape(-1)])
        return {**obs, "rel": rel.astype(np.float32)}

dg.make_env_for = lambda cfg, split="train": Rel(make_env_for(cfg, split))
task = sys.argv[1]
cfg = dg.DaggerConfig(train=TrainConfig(task=task, train_split="sample", seed=0), iterations=int(sys.argv[2]),
                      episodes=int(sys.argv[3]), val_episodes=20, epochs=50)
dg.run_dagger(cfg, f"/tmp/pilots/dagger2-{task}", progress=False)

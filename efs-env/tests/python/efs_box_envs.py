"""Environments of efs-env/tests/gym_box.rs, registered on import: action spaces the bridge
refuses. EfsBox/Unbounded-v0 has a Box of actions with infinite bounds (a controller cannot
clip to them), EfsBox/Matrix-v0 a 2-D Box of actions, EfsBox/Integer-v0 an integer Box."""

import gymnasium as gym
import numpy as np
from gymnasium import spaces


class _Plant(gym.Env):
    action_space = None

    def __init__(self):
        self.observation_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float64)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return np.zeros(2), {}

    def step(self, action):
        return np.zeros(2), 0.0, False, False, {}


class Unbounded(_Plant):
    def __init__(self):
        super().__init__()
        self.action_space = spaces.Box(-np.inf, np.inf, shape=(1,), dtype=np.float32)


class Matrix(_Plant):
    def __init__(self):
        super().__init__()
        self.action_space = spaces.Box(-1.0, 1.0, shape=(2, 2), dtype=np.float32)


class Integer(_Plant):
    def __init__(self):
        super().__init__()
        self.action_space = spaces.Box(-3, 3, shape=(1,), dtype=np.int64)


gym.register("EfsBox/Unbounded-v0", entry_point=Unbounded, max_episode_steps=10)
gym.register("EfsBox/Matrix-v0", entry_point=Matrix, max_episode_steps=10)
gym.register("EfsBox/Integer-v0", entry_point=Integer, max_episode_steps=10)

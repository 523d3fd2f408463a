"""Environments of the bridge tests (efs-env/tests/gym_bridge.rs), registered on import:
`--import tests/python/efs_test_envs.py`.

EfsTest/Point-v0 is a user's own plant: a point mass on a line, pushed left, not at all or
right, rewarded for staying near 0. Its `mode` keyword breaks it on purpose, at step 3 of
every episode: "nan" (a NaN observation), "shape" (an observation of the wrong shape),
"hang" (a step that never returns), "die" (the process exits), "raise" (step raises).
EfsTest/Continuous-v0 has a Box action space, which the bridge refuses.
"""

import os
import sys
import time

import gymnasium as gym
import numpy as np
from gymnasium import spaces


class Point(gym.Env):
    obs_names = ["x", "v"]
    action_names = ["left", "stay", "right"]

    def __init__(self, mode="ok"):
        self.mode = mode
        high = np.array([10.0, 10.0], dtype=np.float64)
        self.observation_space = spaces.Box(-high, high, dtype=np.float64)
        self.action_space = spaces.Discrete(3)
        self.state = None
        self.t = 0

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.state = self.np_random.uniform(-1.0, 1.0, size=2)
        self.t = 0
        return self.state.copy(), {}

    def step(self, action):
        x, v = self.state
        v = 0.9 * v + 0.1 * (int(action) - 1)
        x = x + 0.1 * v
        self.state = np.array([x, v])
        self.t += 1
        obs = self.state.copy()
        if self.t == 3 and self.mode != "ok":
            if self.mode == "nan":
                obs[1] = float("nan")
            elif self.mode == "shape":
                obs = np.zeros(3)
            elif self.mode == "hang":
                time.sleep(1000)
            elif self.mode == "die":
                print("efs test env: dying on purpose", file=sys.stderr, flush=True)
                os._exit(3)
            elif self.mode == "raise":
                raise RuntimeError("the plant broke on purpose")
        terminated = bool(abs(x) < 0.05 and abs(v) < 0.05)
        return obs, -abs(float(x)), terminated, False, {}


class Continuous(gym.Env):
    def __init__(self):
        self.observation_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)


gym.register("EfsTest/Point-v0", entry_point=Point, max_episode_steps=200)
gym.register("EfsTest/Continuous-v0", entry_point=Continuous, max_episode_steps=200)

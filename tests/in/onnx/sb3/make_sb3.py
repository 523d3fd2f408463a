"""Writes the continuous ONNX teacher the tests load: a Stable-Baselines3 TD3 actor for
Pendulum-v1, exported as SB3's docs ("Exporting models", Export to ONNX) export an actor,
with onnxruntime's outputs and SB3's own actions beside it, so that the Rust tests (which
have no Python) check tract and the `unit_scaled` command mapping against them.

Setup (exact versions in requirements.txt beside this script; torch is the CPU or CUDA wheel,
the model runs on the CPU):

    python3 -m venv /work/.venv-sb3 && /work/.venv-sb3/bin/pip install -r tests/in/onnx/sb3/requirements.txt
    /work/.venv-sb3/bin/python tests/in/onnx/sb3/make_sb3.py

Training is seeded (TD3 seed 0, 3000 steps, 1000 of them random warm-up, net_arch [64, 64],
one torch thread); quality is not the point (the actor swings the pendulum poorly). On
another machine or torch build the weights may come out slightly different; the committed
files are the reference.

Files (beside this script):
* td3_pendulum.onnx: `OnnxablePolicy(model.policy.actor)` exported with `torch.onnx.export`:
  input `input` (batch, 3) float32, one output (batch, 1) float32, the action scaled to
  [-1, 1] (tanh inside the graph), not yet mapped to the torque bounds [-2, 2].
* td3_pendulum.expected.csv: 300 observations (every 4th state of the 5 episodes below,
  then 50 drawn uniformly in the observation box): the observation (float32, as repr), then
  as float32 hex bits (`%08x`) and as repr: onnxruntime's output y, the command SB3's
  `unscale_action` makes of it (low + (0.5 * (y + 1.0) * (high - low)) in float32, clipped
  to [low, high]), and SB3's own `model.predict(obs, deterministic=True)` (the torch actor).
* td3_pendulum.episodes.csv: onnxruntime's actor playing Pendulum-v1 (gymnasium, 200 steps)
  reset with seeds 0..4, each command the unscaled onnxruntime output: seed, return (repr
  of the float64 sum of the rewards), length, and the commands as float32 hex bits.
"""

import csv
import os
import sys

import gymnasium as gym
import numpy as np
import onnx
import onnxruntime as ort
import torch as th
from stable_baselines3 import TD3

HERE = os.path.dirname(os.path.abspath(__file__))
ONNX_PATH = os.path.join(HERE, "td3_pendulum.onnx")


class OnnxablePolicy(th.nn.Module):
    """SB3's docs' wrapper: the actor alone, observation in, scaled action out."""

    def __init__(self, actor: th.nn.Module):
        super().__init__()
        self.actor = actor

    def forward(self, observation: th.Tensor) -> th.Tensor:
        # NOTE: You may have to postprocess (unnormalize) actions
        # to the correct bounds (see commented code below)
        return self.actor(observation)


def f32hex(x) -> str:
    return "%08x" % int(np.asarray(x, dtype=np.float32).view(np.uint32))


def main() -> None:
    th.set_num_threads(1)
    env = gym.make("Pendulum-v1")
    model = TD3(
        "MlpPolicy",
        env,
        learning_starts=1000,
        policy_kwargs=dict(net_arch=[64, 64]),
        seed=0,
        device="cpu",
    )
    model.learn(total_timesteps=3000)

    onnxable_model = OnnxablePolicy(model.policy.actor)
    observation_size = model.observation_space.shape
    dummy_input = th.randn(1, *observation_size)
    th.onnx.export(
        onnxable_model,
        dummy_input,
        ONNX_PATH,
        opset_version=17,
        input_names=["input"],
        # Beyond the docs' call: a batch dimension, and the weights inside the .onnx file
        # (torch's dynamo exporter otherwise writes them to td3_pendulum.onnx.data).
        dynamic_axes={"input": {0: "batch"}},
        external_data=False,
    )
    onnx.checker.check_model(onnx.load(ONNX_PATH))
    sess = ort.InferenceSession(ONNX_PATH, providers=["CPUExecutionProvider"])
    input_name = sess.get_inputs()[0].name

    low, high = model.action_space.low, model.action_space.high

    def ort_action(obs: np.ndarray) -> np.ndarray:
        y = sess.run(None, {input_name: obs.reshape(1, -1).astype(np.float32)})[0]
        return y.reshape(-1)

    def unscale(y: np.ndarray) -> np.ndarray:
        # SB3's `unscale_action` (float32 throughout), then the clip to the box.
        return np.clip(low + (0.5 * (y + 1.0) * (high - low)), low, high)

    # Episodes of onnxruntime's actions (the exported actor, unscaled as SB3 does); the
    # states they visit.
    states, episodes = [], []
    for seed in range(5):
        obs, _ = env.reset(seed=seed)
        total, actions = 0.0, []
        while True:
            states.append(obs.copy())
            action = unscale(ort_action(obs))
            actions.append(f32hex(action[0]))
            obs, reward, terminated, truncated, _ = env.step(action)
            total += float(reward)
            if terminated or truncated:
                break
        episodes.append((seed, total, len(actions), " ".join(actions)))
    rng = np.random.default_rng(0)
    rows = [s for k, s in enumerate(states) if k % 4 == 0]  # 250 visited states
    box = env.observation_space
    rows += [rng.uniform(box.low, box.high).astype(np.float32) for _ in range(50)]

    margin = 0
    with open(os.path.join(HERE, "td3_pendulum.expected.csv"), "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(
            ["obs_0", "obs_1", "obs_2", "y_hex", "command_hex", "sb3_hex", "y", "command", "sb3"]
        )
        for obs in rows:
            y = ort_action(obs)
            command = unscale(y)
            # SB3's own action: its unscale_action of the torch actor's output (torch and
            # onnxruntime round the matrix products differently, in the last bits).
            sb3, _ = model.predict(obs, deterministic=True)
            margin = max(margin, float(np.max(np.abs(command - sb3))))
            w.writerow(
                [repr(float(v)) for v in obs]
                + [f32hex(y[0]), f32hex(command[0]), f32hex(sb3[0])]
                + [repr(float(y[0])), repr(float(command[0])), repr(float(sb3[0]))]
            )
    with open(os.path.join(HERE, "td3_pendulum.episodes.csv"), "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(["seed", "return", "length", "commands_hex"])
        for seed, total, length, actions in episodes:
            w.writerow([seed, repr(total), length, actions])
    print(f"episodes: {[round(e[1], 3) for e in episodes]}")
    print(f"largest |unscaled onnxruntime output - SB3 predict|: {margin}")
    print(f"inputs: {[(i.name, i.shape) for i in sess.get_inputs()]}")
    print(f"outputs: {[(o.name, o.shape) for o in sess.get_outputs()]}")


if __name__ == "__main__":
    sys.exit(main())

#!/usr/bin/env python3
"""Generate the continuous-control golden files in ``tests/reference/golden/continuous_control/``.

Writes, under OUT_DIR (default: ``./continuous_control_out``):

    pendulum.csv  mountaincar_continuous.csv

The trajectories come from Gymnasium's own environments (``gymnasium.make(id)``, i.e. with
the TimeLimit / OrderEnforcing / PassiveEnvChecker wrappers and Gymnasium's step limits: 200
for Pendulum-v1, 999 for MountainCarContinuous-v0).

**Actions are float64** (``np.array([a], dtype=np.float64)``): what efs-codegen's
controllers and the bridge pass. The dtype of the action matters to both environments'
arithmetic under numpy 2's promotion rules: a float32 action (``action_space.sample()``)
makes MountainCarContinuous step in float32 where a float64 one steps in float64, and a
clipped action there (a Python float) makes the velocity update float32 again (SPEC notes in
``continuous_control/README.md``). The actions cover the inside of the bounds, the bounds
themselves and beyond (clipped), and 0.

Rerun (from the repository root)::

    python3 -m venv /tmp/venv
    /tmp/venv/bin/pip install gymnasium==1.4.0 numpy==2.4.6
    /tmp/venv/bin/python tests/reference/golden/scripts/continuous_control.py /tmp/ccc_out
    cmp /tmp/ccc_out/pendulum.csv tests/reference/golden/continuous_control/pendulum.csv
    cmp /tmp/ccc_out/mountaincar_continuous.csv \\
        tests/reference/golden/continuous_control/mountaincar_continuous.csv

Deterministic: nothing depends on time, entropy or dict ordering.
"""

import os
import sys

import gymnasium as gym
import numpy as np


def f64(v):
    # binary64 values: 17 significant digits always round-trip.
    return "%.17g" % float(v)


def f32(v):
    # float32 observations: numpy's shortest round-trip float32 string.
    return str(np.float32(v))


def write_csv(path, header, rows):
    os.makedirs(os.path.dirname(path) or ".", exist_ok=True)
    with open(path, "w", newline="") as fh:
        fh.write(",".join(header) + "\n")
        for row in rows:
            fh.write(",".join(row) + "\n")


def actions(rng, n, high, kind):
    """`n` float64 commands of one kind of policy (recorded, so a port never needs these)."""
    if kind == "uniform":  # inside the bounds
        return rng.uniform(-high, high, size=n)
    if kind == "wide":  # beyond the bounds half of the time: the clip
        return rng.uniform(-2.0 * high, 2.0 * high, size=n)
    if kind == "bang":  # the bounds exactly, and 0
        return rng.choice([-high, 0.0, high], size=n)
    if kind in ("pump", "pump_wide"):  # scales of the state feedback below
        return rng.uniform(0.5, 1.0 if kind == "pump" else 1.5, size=n) * high
    raise ValueError(kind)


def command(kind, scale, obs):
    # State feedback that swings the system up (Pendulum) or up the hill (MountainCar): push
    # along the velocity, the last observation component. Others replay their draws.
    if kind.startswith("pump"):
        return scale if obs[-1] >= 0 else -scale
    return scale


def episodes(env_id, state_names, plan):
    """Rows of the episodes in `plan`: (reset seed, policy kind, policy seed)."""
    env = gym.make(env_id)
    high = float(env.action_space.high[0])
    limit = env.spec.max_episode_steps
    rows = []
    for e, (seed, kind, policy_seed) in enumerate(plan):
        obs, _ = env.reset(seed=seed)
        state = np.array(env.unwrapped.state, dtype=np.float64)
        rng = np.random.default_rng(policy_seed)
        commands = actions(rng, limit, high, kind)
        rows.append(
            [str(e), "0", str(seed), str(limit), kind, "", "", "", ""]
            + ["" for _ in state_names]
            + [f64(s) for s in state]
            + [f32(o) for o in obs]
        )
        for t in range(limit):
            before = state
            a = np.array([command(kind, commands[t], obs)], dtype=np.float64)
            obs, reward, terminated, truncated, _ = env.step(a)
            state = np.array(env.unwrapped.state, dtype=np.float64)
            rows.append(
                [str(e), str(t + 1), str(seed), str(limit), kind, f64(a[0]), f64(reward)]
                + [str(int(terminated)), str(int(truncated))]
                + [f64(s) for s in before]
                + [f64(s) for s in state]
                + [f32(o) for o in obs]
            )
            if terminated or truncated:
                break
    return rows


def header(state_names, n_obs):
    return (
        ["episode", "step", "reset_seed", "max_episode_steps", "policy", "action", "reward"]
        + ["terminated", "truncated"]
        + [f"before_{s}" for s in state_names]
        + [f"after_{s}" for s in state_names]
        + [f"obs{i}" for i in range(n_obs)]
    )


def main():
    out = sys.argv[1] if len(sys.argv) > 1 else "continuous_control_out"
    kinds = ["uniform", "wide", "bang", "pump", "pump_wide"]
    # Pendulum: 200 steps, never terminates; 15 episodes.
    plan = [(s, kinds[s % 5], 1000 + s) for s in range(15)]
    names = ["theta", "theta_dot"]
    write_csv(
        os.path.join(out, "pendulum.csv"),
        header(names, 3),
        episodes("Pendulum-v1", names, plan),
    )
    # MountainCarContinuous: the pumping episodes reach the goal (terminated); 10 episodes.
    plan = [(s, kinds[s % 5], 2000 + s) for s in range(10)]
    names = ["position", "velocity"]
    write_csv(
        os.path.join(out, "mountaincar_continuous.csv"),
        header(names, 2),
        episodes("MountainCarContinuous-v0", names, plan),
    )


if __name__ == "__main__":
    main()

#!/usr/bin/env python3
"""Convert the EFS-RL authors' CartPole pickle into an efs-codegen behaviour CSV.

The pickle (data/cartpole.pickle in github.com/hengzhe-zhang/EFS-RL) holds ``(X, y)``:
``X`` is a list with one copy of the observations per action (each 10 000 x 4:
cart position, cart velocity, pole angle, pole angular velocity, Gym's order) and
``y`` one 0/1 target per action, ``y[k][i] == 1`` when the teacher took action k at
row i. ``imitation_learning.py`` fits one EFS regressor per (X[k], y[k]).

The CSV is what ``efs-codegen dataset check --env cartpole`` and
``derive --env cartpole --data`` read::

    episode,step,x,x_dot,theta,theta_dot,action

The pickle has no episode column. Episodes are recovered from CartPole's Euler
integrator, under which x[t+1] == x[t] + 0.02 * x_dot[t] up to rounding inside an
episode; a row that breaks it starts a new episode (the authors' file has 50 episodes of
200 steps, Gym's CartPole-v0 limit). Episodes matter to us only for the held-out split,
which the authors do not have; the benchmark turns it off.

Usage: python3 convert.py /path/to/EFS-RL/data/cartpole.pickle /tmp/cartpole_authors.csv

Needs numpy (the pickle holds numpy arrays).
"""

import argparse
import pickle
import sys

import numpy as np

OBS_NAMES = ["x", "x_dot", "theta", "theta_dot"]
# CartPole's time step (gym's `tau`): the Euler step of the position.
TAU = 0.02
# Inside an episode the position update is exact up to a few ulps; a reset jumps by far
# more than this.
BREAK_TOLERANCE = 1e-9


def load(path):
    """Return (obs [n x 4], actions [n]) from the authors' pickle, checking its layout."""
    try:
        with open(path, "rb") as f:
            xs, ys = pickle.load(f)
    except (OSError, pickle.UnpicklingError, EOFError, ValueError, TypeError) as e:
        sys.exit(f"{path}: cannot read the authors' (X, y) pickle: {e}")
    xs = [np.asarray(x, dtype=np.float64) for x in xs]
    ys = [np.asarray(y) for y in ys]
    if len(xs) != len(ys) or len(xs) < 2:
        sys.exit(f"{path}: expected (X, y) with one entry per action, got {len(xs)} and {len(ys)}")
    obs = xs[0]
    if obs.ndim != 2 or obs.shape[1] != len(OBS_NAMES):
        sys.exit(f"{path}: expected observations of shape (n, 4), got {obs.shape}")
    for k, x in enumerate(xs[1:], start=1):
        if not np.array_equal(x, obs):
            sys.exit(f"{path}: the observations of action {k} differ from those of action 0")
    targets = np.stack(ys)
    if targets.shape != (len(xs), obs.shape[0]) or not np.isin(targets, (0, 1)).all():
        sys.exit(f"{path}: the targets are not one 0/1 indicator per action and row")
    if not (targets.sum(axis=0) == 1).all():
        sys.exit(f"{path}: some rows have no action or more than one")
    if not np.isfinite(obs).all():
        sys.exit(f"{path}: non-finite observations")
    return obs, targets.argmax(axis=0)


def episodes_of(obs):
    """Episode number and step of every row, from breaks in the Euler position update."""
    predicted = obs[:-1, 0] + TAU * obs[:-1, 1]
    starts = np.abs(obs[1:, 0] - predicted) > BREAK_TOLERANCE
    episode = np.concatenate([[0], np.cumsum(starts)])
    step = np.zeros(len(obs), dtype=np.int64)
    for i in range(1, len(obs)):
        step[i] = 0 if starts[i - 1] else step[i - 1] + 1
    return episode, step


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("pickle", help="the authors' data/cartpole.pickle")
    p.add_argument("csv", help="the behaviour CSV to write (keep it outside the repository)")
    a = p.parse_args()
    obs, actions = load(a.pickle)
    episode, step = episodes_of(obs)
    with open(a.csv, "w", newline="\n") as f:
        f.write(",".join(["episode", "step", *OBS_NAMES, "action"]) + "\n")
        for i in range(len(obs)):
            # repr() is the shortest text that reads back to the same float: the CSV is exact.
            cells = [str(episode[i]), str(step[i]), *(repr(float(v)) for v in obs[i])]
            f.write(",".join([*cells, str(int(actions[i]))]) + "\n")
    lengths = np.bincount(episode)
    print(
        f"wrote {a.csv}: {len(obs)} rows, {len(lengths)} episodes "
        f"({lengths.min()}-{lengths.max()} steps), action counts {np.bincount(actions).tolist()}"
    )


if __name__ == "__main__":
    main()

#!/usr/bin/env python3
"""Regenerate the classic-control golden files in ``tests/reference/golden/classic_control/``.

Writes, under OUT_DIR (default: ``./classic_control_out``):

    cartpole.csv  acrobot.csv  mountaincar.csv
    vectors/rng_vectors.csv  vectors/f32_trig_vectors.csv  vectors/pow2_vectors.csv

The trajectories come from Gymnasium's own environments (``gymnasium.make(id,
max_episode_steps=N)``, i.e. with the TimeLimit / OrderEnforcing / PassiveEnvChecker
wrappers); the three vector files probe the numerics the ports must copy (SeedSequence +
PCG64, numpy's float32 cos/sin kernel, glibc ``pow(x, 2.0)``). The format is described in
``classic_control/README.md``; the maths in ``classic_control/SPEC.md``.

This script is a reconstruction: the original generator was not shipped with the data.
Everything it needs that the data does not record (policy seeds, the seeds and ranges of
the vector inputs) was recovered from the vendored files and is written down below.

Rerun (from the repository root)::

    python3 -m venv /tmp/venv
    /tmp/venv/bin/pip install -r tests/reference/golden/scripts/classic_control.requirements.txt
    #   (= gymnasium==1.4.0 numpy==2.4.6)
    /tmp/venv/bin/python tests/reference/golden/scripts/classic_control.py /tmp/cc_out
    for f in cartpole.csv acrobot.csv mountaincar.csv vectors/rng_vectors.csv \\
             vectors/f32_trig_vectors.csv vectors/pow2_vectors.csv; do
        cmp /tmp/cc_out/$f tests/reference/golden/classic_control/$f && echo "same: $f"
    done
    (cd /tmp/cc_out && sha256sum *.csv vectors/*.csv)

Verified: on CPython 3.11.7, gymnasium 1.4.0, numpy 2.4.6, Debian 12 glibc 2.36, x86-64
(AVX2+FMA and AVX-512 present), all six files come out byte-identical to the vendored
ones (6 of 6; SHA-256 sums in ``tests/reference/golden/README.md``), both with numpy's
default dispatch (X86_V4) and with ``NPY_DISABLE_CPU_FEATURES="X86_V4 AVX512_ICL
AVX512_SPR"`` (X86_V3, what the original machine found). The run takes about a second and
is deterministic: nothing depends on time, entropy or dict ordering.

What the result depends on besides the pinned packages (see SPEC.md §0.3, §2.5, §2.7):

* glibc's libm (``sin``, ``cos``, ``pow``, ``cosf``, ``sinf``). Another libm (musl,
  macOS, Windows) or another glibc version may change last bits in the Acrobot and
  MountainCar trajectories, in ``pow2_vectors.csv`` (whose rows are *selected* by
  "glibc pow differs from x*x", so a different pow changes which rows appear) and in the
  ``libm_*`` columns of ``f32_trig_vectors.csv``.
* numpy's float32 cos/sin kernel: the FMA path (x86-64 with AVX2/FMA3 or AVX-512,
  aarch64). On an x86-64 CPU without FMA numpy falls back to libm, which changes the Acrobot
  reset observations and the ``numpy_*`` columns of ``f32_trig_vectors.csv``. (Checked:
  with ``NPY_DISABLE_CPU_FEATURES="X86_V3 X86_V4 AVX512_ICL AVX512_SPR"`` acrobot.csv and
  f32_trig_vectors.csv differ from the vendored files; the other four still match.)
"""

import ctypes
import math
import os
import struct
import sys

import gymnasium as gym
import numpy as np
from gymnasium.utils import seeding

# --------------------------------------------------------------------------------------
# Formatting. Every number is printed so that parsing it gives the exact value back.


def f64(v):
    # binary64 state values: 17 significant digits always round-trip.
    return "%.17g" % float(v)


def f32(v):
    # float32 observations: numpy's shortest round-trip float32 string (str(np.float32)),
    # e.g. "0.013696169", "-8.47898e-05", "0.0".
    return str(np.float32(v))


def opt(v, fmt=str):
    # Empty cell for "not given" (reset rows have no action; seed=None; default bounds).
    return "" if v is None else fmt(v)


def write_csv(path, header, rows):
    # One header line, no quoting, "\n" line ends (the csv module would write "\r\n").
    os.makedirs(os.path.dirname(path) or ".", exist_ok=True)
    with open(path, "w", newline="") as fh:
        fh.write(",".join(header) + "\n")
        for row in rows:
            fh.write(",".join(row) + "\n")


# --------------------------------------------------------------------------------------
# Policies. They read the float32 observation the environment returned (numpy float32
# scalars with Python-float constants, so under numpy 2's promotion rules the arithmetic
# is float32). The actions are recorded in the CSV, so a port never needs these; they only
# decide which states the episodes visit.


def cp_lean(obs):
    # Push right iff the pole leans (or is rotating) to the right.
    return 1 if obs[2] + 0.5 * obs[3] > 0 else 0


def cp_linear(obs):
    x, x_dot, theta, theta_dot = obs
    return 1 if 0.1 * x + 0.5 * x_dot + 3.0 * theta + theta_dot > 0 else 0


def mc_velocity(obs):
    # Push in the direction of motion; at rest, push right.
    return 2 if obs[1] >= 0 else 0


def mc_closed_form(obs):
    # Z. Xiao's closed-form MountainCar-v0 policy (ZhiqingXiao/OpenAIGymSolution).
    position, velocity = obs
    lb = min(-0.09 * (position + 0.25) ** 2 + 0.03, 0.3 * (position + 0.9) ** 4 - 0.008)
    ub = -0.07 * (position + 0.38) ** 2 + 0.07
    return 2 if lb < velocity < ub else 0


def ac_closed_form(obs):
    # Z. Xiao's closed-form Acrobot-v1 policy (ZhiqingXiao/OpenAIGymSolution).
    x0, y0, x1, y1, v0, v1 = obs
    if v1 < -0.3:
        return 0
    if v1 > 0.3:
        return 2
    y = y1 + x0 * y1 + x1 * y0
    return 0 if y > 0.0 else 2


def ac_dtheta2(obs):
    # Torque in the direction of the second joint's angular velocity.
    return 2 if obs[5] > 0 else 0


def const_left(obs):
    return 0


POLICIES = {
    "cp_lean": cp_lean,
    "cp_linear": cp_linear,
    "mc_velocity": mc_velocity,
    "mc_closed_form": mc_closed_form,
    "ac_closed_form": ac_closed_form,
    "ac_dtheta2": ac_dtheta2,
    "const_left": const_left,
}

# --------------------------------------------------------------------------------------
# Episode schedules (the inventory tables of classic_control/README.md).
#
# Each entry: (reset_seed, (low, high) or None, max_episode_steps, variant, policy,
# policy_seed). reset_seed None = reset(seed=None): the environment RNG continues from the
# previous episode. policy_seed is used only by "random", whose actions are
# numpy.random.default_rng(policy_seed).integers(n), one call per step; the seeds were
# recovered from the recorded actions: 100 + episode (CartPole), 200 + episode
# (MountainCar), 300 + episode (Acrobot), except CartPole ep 29, which replays ep 0
# (reset seed 0, policy seed 100) under a 17-step limit so that the terminating step 17 is
# also the truncating one.


def _table(base, rows):
    out = []
    for ep, (seed, bounds, limit, variant, policy, *pseed) in enumerate(rows):
        if policy == "random":
            pseed = pseed[0] if pseed else base + ep
        else:
            pseed = None
        out.append((seed, bounds, limit, variant, policy, pseed))
    return out


D = "default"
R = "random"

CARTPOLE = _table(100, (
    [(s, None, 500, D, R) for s in range(0, 10)]
    + [(s, None, 500, D, "cp_lean") for s in range(10, 20)]
    + [
        (20, None, 1001, D, "cp_linear"),
        (21, None, 1001, D, "cp_linear"),
        (0, None, 1001, D, "cp_lean"),  # runs out of bounds (x > 2.4) at step 582
        (23, None, 500, "semi_implicit", "cp_lean"),
        (24, None, 500, "semi_implicit", R),
        (25, (-0.2, 0.2), 500, D, R),
        (26, None, 200, D, "cp_lean"),
        (None, None, 500, D, "cp_lean"),
        (None, None, 500, D, R),
        (0, None, 17, D, R, 100),  # terminated and truncated on the same step
    ]
))

ACROBOT = _table(300, (
    [(s, None, 500, D, R) for s in range(0, 10)]
    + [(s, None, 500, D, "ac_dtheta2") for s in range(10, 20)]
    + [(s, None, 500, D, "ac_closed_form") for s in range(20, 24)]
    + [
        (24, (-12.0, 12.0), 100, D, R),  # multi-turn angle wrapping
        (25, (-12.0, 12.0), 100, D, "ac_dtheta2"),
        (26, None, 500, "nips", "ac_dtheta2"),
        (27, None, 200, "nips", R),
        (None, None, 500, D, "ac_dtheta2"),  # hits the 4*pi velocity clip at step 160
        (None, None, 150, D, R),
    ]
))

MOUNTAINCAR = _table(200, (
    [(s, None, 200, D, R) for s in range(0, 10)]
    + [(s, None, 200, D, "mc_velocity") for s in range(10, 20)]
    + [(s, None, 200, D, "mc_closed_form") for s in range(20, 24)]
    + [
        (2, None, 200, D, "mc_velocity"),
        (3, None, 200, D, "mc_velocity"),
        (24, (-1.2, -1.15), 200, D, "const_left"),  # pinned against the left wall
        (25, (-1.2, 0.5), 300, D, R),
        (26, None, 100, D, "mc_velocity"),
        (None, None, 200, D, "mc_velocity"),
        (None, None, 200, D, R),
        (10, None, 122, D, "mc_velocity"),  # ep 10 again: terminates exactly at the limit
    ]
))


def set_variant(env, variant):
    # Variants are attributes of the unwrapped environment, not constructor arguments.
    if variant == "semi_implicit":
        env.unwrapped.kinematics_integrator = "semi-implicit"
    elif variant == "nips":
        env.unwrapped.book_or_nips = "nips"
    else:
        assert variant == "default", variant


def run_file(env_id, state_names, n_obs, schedule, reset_state_fmt=f64):
    header = (
        ["episode", "step", "reset_seed", "reset_low", "reset_high", "max_episode_steps",
         "variant", "policy", "action", "reward", "terminated", "truncated"]
        + ["before_" + s for s in state_names]
        + ["after_" + s for s in state_names]
        + ["obs%d" % i for i in range(n_obs)]
    )
    rows = []
    env_rng = None  # the previous episode's environment RNG, for seed=None resets
    for ep, (seed, bounds, limit, variant, policy, pseed) in enumerate(schedule):
        # A fresh gym.make per episode (each episode has its own TimeLimit); a seed=None
        # episode takes over the previous environment's Generator, which is what makes
        # "the RNG continues from the previous episode" hold.
        env = gym.make(env_id, max_episode_steps=limit)
        set_variant(env, variant)
        if seed is None:
            assert env_rng is not None, "a continuing episode needs a previous one"
            env.unwrapped.np_random = env_rng
        options = None if bounds is None else {"low": bounds[0], "high": bounds[1]}
        obs, _ = env.reset(seed=seed, options=options)
        env_rng = env.unwrapped.np_random

        low, high = (None, None) if bounds is None else bounds
        common = [str(ep), None, opt(seed), opt(low, repr), opt(high, repr), str(limit),
                  variant, policy]

        def row(step, action, reward, term, trunc, before, after, obs):
            r = list(common)
            r[1] = str(step)
            return r + [
                opt(action), opt(reward, lambda v: repr(float(v))),
                opt(term, lambda v: str(int(v))), opt(trunc, lambda v: str(int(v))),
            ] + ([""] * len(state_names) if before is None else [f64(v) for v in before]) \
              + [f64(v) for v in after] + [f32(v) for v in obs]

        # On reset rows Acrobot's state is float32; f64() widens it exactly.
        rows.append(row(0, None, None, None, None, None, list(env.unwrapped.state), obs))

        n_actions = int(env.action_space.n)
        act_rng = np.random.default_rng(pseed) if policy == "random" else None
        choose = POLICIES.get(policy)
        step = 0
        while True:
            action = int(act_rng.integers(n_actions)) if act_rng is not None else choose(obs)
            before = list(env.unwrapped.state)
            obs, reward, terminated, truncated, _ = env.step(action)
            step += 1
            rows.append(row(step, action, reward, terminated, truncated, before,
                            list(env.unwrapped.state), obs))
            if terminated or truncated:
                break
        env.close()
    return header, rows


# --------------------------------------------------------------------------------------
# vectors/rng_vectors.csv: SeedSequence -> PCG64 raw outputs and the reset uniforms derived
# from them (SPEC.md §0.2). The seeds give SeedSequence entropy of one to four 32-bit
# words, including the word boundaries 2**32 - 1 / 2**32 and 2**64 - 1 / 2**64.

RNG_SEEDS = [0, 1, 2, 42, 123, 1000, 2**31 - 1, 2**32 - 1, 2**32, 2**40 + 7,
             2**64 - 1, 2**64, 10**30]
RNG_DRAWS = 8


def rng_vectors():
    header = ["seed", "k", "raw_u64_hex", "next_double", "cartpole_uniform",
              "mountaincar_uniform", "acrobot_uniform_f32"]
    rows = []
    for seed in RNG_SEEDS:
        # Gymnasium's own seeding helper, so the streams are exactly the environments'.
        raw = seeding.np_random(seed)[0].bit_generator.random_raw(RNG_DRAWS)
        cp = seeding.np_random(seed)[0].uniform(-0.05, 0.05, size=RNG_DRAWS)
        mc = seeding.np_random(seed)[0].uniform(-0.6, -0.4, size=RNG_DRAWS)
        ac = seeding.np_random(seed)[0].uniform(-0.1, 0.1, size=RNG_DRAWS).astype(np.float32)
        for k in range(RNG_DRAWS):
            u = int(raw[k])
            rows.append([str(seed), str(k), "%016x" % u, f64((u >> 11) * 2.0**-53),
                         f64(cp[k]), f64(mc[k]), f32(ac[k])])
    return header, rows


# --------------------------------------------------------------------------------------
# vectors/f32_trig_vectors.csv: numpy's float32 cos/sin (what Acrobot's reset observation
# uses) next to glibc's cosf/sinf. Inputs: 3000 draws in the default Acrobot reset range,
# 1500 in the +-12 custom range of the goldens, 300 in +-1000 (argument reduction with
# q != 0), all from default_rng(12345) in that order, then a few hand-picked values.

TRIG_SEED = 12345
TRIG_SPECIAL = [0.0, -0.0, 0.1, -0.1, 1e-30, math.pi / 4, math.pi / 2, math.pi]


def f32_bits(v):
    return "%08x" % int(np.float32(v).view(np.uint32))


def f32_trig_vectors():
    rng = np.random.default_rng(TRIG_SEED)
    x = np.concatenate([
        rng.uniform(-0.1, 0.1, size=3000).astype(np.float32),
        rng.uniform(-12.0, 12.0, size=1500).astype(np.float32),
        rng.uniform(-1000.0, 1000.0, size=300).astype(np.float32),
        np.array(TRIG_SPECIAL, dtype=np.float32),
    ])
    np_cos = np.cos(x)
    np_sin = np.sin(x)
    libm = ctypes.CDLL("libm.so.6")
    for fn in (libm.cosf, libm.sinf):
        fn.restype = ctypes.c_float
        fn.argtypes = [ctypes.c_float]
    header = ["x_bits", "x", "numpy_cos_bits", "numpy_cos", "numpy_sin_bits", "numpy_sin",
              "libm_cosf_bits", "libm_sinf_bits"]
    rows = []
    for xi, c, s in zip(x, np_cos, np_sin):
        rows.append([f32_bits(xi), f32(xi), f32_bits(c), f32(c), f32_bits(s), f32(s),
                     f32_bits(libm.cosf(float(xi))), f32_bits(libm.sinf(float(xi)))])
    return header, rows


# --------------------------------------------------------------------------------------
# vectors/pow2_vectors.csv: the first 300 draws of default_rng(777).uniform(-30, 30) for
# which glibc pow(x, 2.0) != x*x (about 0.09% of draws; the 300th is at index 341090). The
# range covers the Acrobot velocities (|w2| <= 9*pi) and d2. The square is taken the way
# Acrobot takes it, numpy float64 scalar ** 2, which calls libm pow; math.pow (also libm
# pow) must agree.

POW_SEED = 777
POW_COUNT = 300
POW_CHUNK = 100_000


def f64_bits(v):
    return struct.pack(">d", float(v)).hex()


def pow2_vectors():
    rng = np.random.default_rng(POW_SEED)
    found = []
    while len(found) < POW_COUNT:
        # Chunking does not change the stream: each double is one draw, in order.
        for x in rng.uniform(-30.0, 30.0, size=POW_CHUNK):
            p = float(np.float64(x) ** 2)
            assert p == math.pow(float(x), 2.0)
            m = float(x) * float(x)
            if p != m:
                found.append((float(x), p, m))
                if len(found) == POW_COUNT:
                    break
    header = ["x", "x_bits", "glibc_pow_x_2", "pow_bits", "x_times_x", "mul_bits"]
    rows = [[f64(x), f64_bits(x), f64(p), f64_bits(p), f64(m), f64_bits(m)]
            for x, p, m in found]
    return header, rows


# --------------------------------------------------------------------------------------


def main(argv):
    out = argv[1] if len(argv) > 1 else "classic_control_out"
    # The numbers are only meaningful with the pinned versions; refuse to produce
    # "golden" files from anything else.
    assert gym.__version__ == "1.4.0", gym.__version__
    assert np.__version__ == "2.4.6", np.__version__

    jobs = [
        ("cartpole.csv", lambda: run_file(
            "CartPole-v1", ["x", "x_dot", "theta", "theta_dot"], 4, CARTPOLE)),
        ("acrobot.csv", lambda: run_file(
            "Acrobot-v1", ["theta1", "theta2", "dtheta1", "dtheta2"], 6, ACROBOT)),
        ("mountaincar.csv", lambda: run_file(
            "MountainCar-v0", ["position", "velocity"], 2, MOUNTAINCAR)),
        ("vectors/rng_vectors.csv", rng_vectors),
        ("vectors/f32_trig_vectors.csv", f32_trig_vectors),
        ("vectors/pow2_vectors.csv", pow2_vectors),
    ]
    for name, job in jobs:
        header, rows = job()
        write_csv(os.path.join(out, name), header, rows)
        print("%s: %d rows" % (name, len(rows)))


if __name__ == "__main__":
    main(sys.argv)

#!/usr/bin/env python3
"""Regenerate the Industrial Benchmark golden trajectories (``../industrial_benchmark/ib_*.csv``).

The files record trajectories of the *original* Siemens Industrial Benchmark (class
``IDS`` of GitHub ``siemens/industrialbenchmark``, commit
``afeed6933ed1aff760a350f6300ae963bfc7bc04``, folder ``industrial_benchmark_python/``)
together with every random number it drew. This script imports that code unmodified;
it only wraps the functions of the global ``numpy.random`` module that the original
calls, so that each draw is logged (and passed through unchanged) while the
simulator runs. The actions come from a separate ``numpy.random.default_rng`` stream,
so they never touch the simulator's global MT19937 stream.

This is a reconstruction: the original generator was not shipped. It has been checked
to reproduce all nine ``ib_*.csv`` files byte for byte and, with ``--manifest``, also
``manifest.json`` (see "Verified" below).

How to rerun (from the root of this repository)
-----------------------------------------------

1. The original implementation at the pinned commit::

       git clone https://github.com/siemens/industrialbenchmark /tmp/industrialbenchmark
       git -C /tmp/industrialbenchmark checkout afeed6933ed1aff760a350f6300ae963bfc7bc04

2. The pinned interpreter and libraries. CPython 3.11.7 (``pyenv install 3.11.7`` if
   needed); numpy 1.23.5 is required anyway because ``IDS.py`` calls ``np.float``,
   which numpy 1.24 removed::

       python3.11 -m venv /tmp/ibvenv
       /tmp/ibvenv/bin/pip install numpy==1.23.5 scipy==1.10.1

3. Generate into a scratch folder (x86-64 Linux, glibc; see "Platform" below)::

       /tmp/ibvenv/bin/python tests/reference/golden/scripts/industrial_benchmark.py \\
           --ib-repo /tmp/industrialbenchmark --out /tmp/ib_out --manifest

4. Verify against the vendored files (the script also prints each file's SHA-256 and
   whether it matches ``manifest.json``; it exits 1 on any mismatch)::

       for f in tests/reference/golden/industrial_benchmark/ib_*.csv \\
                tests/reference/golden/industrial_benchmark/manifest.json; do
           cmp "$f" "/tmp/ib_out/$(basename "$f")" && echo "identical: $(basename "$f")"
       done

   ``--selftest`` additionally replays the original repository's own regression test
   (``test_data/markovStates*.csv``) with the recording wrappers active, to show that
   recording does not disturb the random stream.

Platform
--------

The vendored files were made on x86-64 with AVX2 and no AVX-512, where numpy 1.23.5's
float64 ``exp``/``sin``/``cos``/``pow`` are glibc's and its bundled OpenBLAS uses the
Haswell (or Zen) ``ddot`` kernel for the cost convolution. On a CPU *with* AVX-512 both
would take other code paths and many files would differ in the last digit of ``h``,
``he``, ``hv``, ``hg``, ``coc``, ``oc``, ``mc``, ``c``, ``cost``... So when
``/proc/cpuinfo`` shows ``avx512f``, the script exports, before importing numpy (values
already set win)::

    NPY_DISABLE_CPU_FEATURES="AVX512F AVX512CD AVX512_SKX AVX512_CLX AVX512_CNL AVX512_ICL"
    OPENBLAS_CORETYPE=Haswell

Each of the two is needed on such a CPU: without the first, all nine files differ
(``ib_p050_zero.csv`` too); without the second, all but ``ib_p050_zero.csv`` differ
(only ``oc``/``c``/``cost``/``reward``). ``OPENBLAS_CORETYPE=Zen`` or ``Sandybridge``
give the same bytes as ``Haswell``; ``SkylakeX`` does not.

Verified
--------

On CPython 3.11.7, numpy 1.23.5, SciPy 1.10.1 (pip wheels), glibc 2.36, x86-64 on a
CPU with AVX-512 (so with the two overrides above): all nine ``ib_*.csv`` files and
``manifest.json`` are byte-identical to the vendored ones (``cmp``, and the SHA-256
sums in ``manifest.json``); ``--selftest`` gives a maximum difference of 2.27e-13 to
the original's ``test_data/``, the 2.3e-13 that README.md quotes. Not run on a CPU
without AVX-512, where no override is set and the same bytes are expected, as that is
how the vendored files were made.

How the layout was inferred
---------------------------

From the vendored files themselves: the action sequences are PCG64
``default_rng(action_seed)`` outputs (``integers(0, 27)`` per discrete step,
``uniform(lo, hi, 3)`` per continuous step); ``push_fatigue`` uses action 7 for steps
1..300 without touching that generator, then draws as ``discrete``; ``zero`` is
discrete action 13 every step (its ``action_seed`` 0 is never used); the setpoint is
passed as a float; every float is ``repr(float(x))``.
"""

import argparse
import hashlib
import json
import os
import sys


def _cpu_has_avx512f():
    try:
        with open("/proc/cpuinfo") as f:
            return any(line.startswith("flags") and " avx512f" in line for line in f)
    except OSError:
        return False


# The vendored files were made on a CPU without AVX-512. On a CPU with it, two libraries
# would pick other code paths and move some values by one ulp:
# * numpy 1.23 dispatches float64 sin/exp/... to its own AVX-512 kernels instead of
#   glibc's (seen: the shift step H via np.sin, the latents via np.exp);
# * numpy's bundled OpenBLAS picks its SkylakeX ddot kernel for np.dot, whose 10-term
#   sum (the cost convolution oc) rounds differently from the Haswell/Zen kernels.
# Both read their variables once, when numpy is imported, so set them before that, and
# only on such a CPU: elsewhere numpy would warn about disabling absent features. A value
# already exported wins.
if _cpu_has_avx512f():
    os.environ.setdefault(
        "NPY_DISABLE_CPU_FEATURES",
        "AVX512F AVX512CD AVX512_SKX AVX512_CLX AVX512_CNL AVX512_ICL",
    )
    os.environ.setdefault("OPENBLAS_CORETYPE", "Haswell")

import numpy as np  # noqa: E402

PINNED = {"python": "3.11.7", "numpy": "1.23.5", "scipy": "1.10.1"}
COMMIT = "afeed6933ed1aff760a350f6300ae963bfc7bc04"
STEPS = 1000

# (file, setpoint, stationary, policy, env seed, action seed), as in manifest.json.
# The env seed goes to IDS's constructor (global MT19937); the action seed to a separate
# PCG64 generator that only the policy uses.
RUNS = [
    ("ib_p000_discrete.csv", 0, True, "discrete", 1000, 5000),
    ("ib_p010_discrete.csv", 10, True, "discrete", 1010, 5010),
    ("ib_p050_discrete.csv", 50, True, "discrete", 1050, 5050),
    ("ib_p100_discrete.csv", 100, True, "discrete", 1100, 5100),
    ("ib_p050_continuous.csv", 50, True, "continuous", 2050, 6050),
    ("ib_p020_continuous_wide.csv", 20, True, "continuous_wide", 2020, 6020),
    ("ib_p050_zero.csv", 50, True, "zero", 3050, 0),
    ("ib_p080_push_fatigue.csv", 80, True, "push_fatigue", 3080, 7080),
    ("ib_p050_nonstationary_continuous.csv", 50, False, "continuous", 4050, 8050),
]

# Column order of the CSV files and, per column, how it is printed: "f" = shortest
# round-trip float (repr), "i" = plain integer.
COLUMNS = (
    [("step", "i"), ("action_index", "i"), ("a_v", "f"), ("a_g", "f"), ("a_h", "f")]
    + [("d_exp_g", "f"), ("d_exp_v", "f"), ("d_unif_g", "f"), ("d_unif_v", "f")]
    + [("d_bern_g", "i"), ("d_bern_v", "i"), ("d_alpha_drawn", "i"), ("d_alpha_normal", "f")]
    + [("d_cons_normal", "f"), ("d_sp_newseq", "i"), ("d_sp_len", "i")]
    + [("d_sp_u_rate", "f"), ("d_sp_u_zero", "f"), ("d_sp_flip_drawn", "i"), ("d_sp_flip_u", "f")]
    + [(k, "f") for k in ("p", "v", "g", "h", "f", "c", "cost", "reward")]
    + [(k, "f") for k in ("he", "ve", "ge", "hv", "hg", "fb", "coc", "oc")]
    + [("o%d" % i, "f") for i in range(10)]
    + [("gs_domain", "i"), ("gs_sys_response", "i"), ("gs_phi_idx", "i"), ("mc", "f")]
    + [("sp_rate", "f"), ("sp_step", "i"), ("sp_len", "i")]
)

NAN = float("nan")


def fmt(value, kind):
    if kind == "i":
        return str(int(value))
    # float() first: the Goldstone reward (mc) comes out of np.vectorize as a 0-d array,
    # whose repr is "array(...)". repr(float) is the shortest round-trip form, prints nan
    # as "nan" and keeps the sign of -0.0, as the files have it.
    return repr(float(value))


def discrete_delta(index):
    """The 27-action encoding (SPEC §8): first component varies slowest."""
    return (index // 9 - 1, (index // 3) % 3 - 1, index % 3 - 1)


# --- recording the simulator's random draws -------------------------------------------

# The functions of the global numpy.random module that IDS.py calls. The original looks
# them up as np.random.<name> at call time, so replacing the module attributes is enough
# to see every draw without touching its code.
WRAPPED = ("randint", "rand", "exponential", "binomial", "normal", "randn")
LOG = []


def install_recorders():
    for name in WRAPPED:
        real = getattr(np.random, name)

        def recorder(*args, _real=real, _name=name, **kwargs):
            value = _real(*args, **kwargs)
            LOG.append((_name, args, kwargs, value))
            return value

        setattr(np.random, name, recorder)


def take(name, args=None):
    """Pop the next logged draw, insisting that it is the one SPEC §6.1 expects here."""
    if not LOG:
        raise AssertionError("expected a %s draw, the log is empty" % name)
    got, got_args, kwargs, value = LOG.pop(0)
    if got != name or kwargs or (args is not None and tuple(got_args) != tuple(args)):
        raise AssertionError("expected %s%s, got %s%s" % (name, args or "", got, got_args))
    return value


def take_sequence():
    """The three draws of defineNewSequence (randint(1, 100), rand(), rand())."""
    return take("randint", (1, 100)), take("rand", ()), take("rand", ())


def take_step(env, draws, nonstationary, newseq_possible):
    """Split one step's log into the d_* columns, checking the draw pattern.

    Called after the step, so env.state holds the values the step used for the
    conditional draws (ge/ve for the Bernoulli probabilities, hv/hg for draw 7).
    """
    if nonstationary:
        # A new sequence starts at the top of updateSetPoint when its counter ran out;
        # the flip uniform follows only if the unclipped setpoint left [0, 100].
        if newseq_possible and LOG and LOG[0][0] == "randint":
            draws["d_sp_newseq"] = 1
            draws["d_sp_len"], draws["d_sp_u_rate"], draws["d_sp_u_zero"] = take_sequence()
            # The step counter restarts at 0 and is then incremented once.
            if env._p_step != 1 or env._p_steps != draws["d_sp_len"]:
                raise AssertionError("new setpoint sequence drawn at the wrong time")
        if LOG and LOG[0][0] == "rand" and LOG[1][0] == "exponential":
            draws["d_sp_flip_drawn"] = 1
            draws["d_sp_flip_u"] = take("rand", ())
    draws["d_exp_g"] = take("exponential", (0.1,))
    draws["d_exp_v"] = take("exponential", (0.1,))
    draws["d_unif_g"] = take("rand", ())
    draws["d_unif_v"] = take("rand", ())
    # The Bernoulli probabilities must be exactly clip(ge or ve, 0.001, 0.999): this ties
    # the logged draws to the state columns written next to them.
    draws["d_bern_g"] = take("binomial", (1, np.clip(env.state["ge"], 0.001, 0.999)))
    draws["d_bern_v"] = take("binomial", (1, np.clip(env.state["ve"], 0.001, 0.999)))
    if max(env.state["hv"], env.state["hg"]) == 5.0:
        draws["d_alpha_drawn"] = 1
        draws["d_alpha_normal"] = take("normal", (2.4, 0.4))
    draws["d_cons_normal"] = take("randn", ())
    if LOG:
        raise AssertionError("unexpected extra draws: %r" % LOG)


def empty_draws():
    return {
        "d_bern_g": 0, "d_bern_v": 0, "d_alpha_drawn": 0, "d_alpha_normal": NAN,
        "d_sp_newseq": 0, "d_sp_len": 0, "d_sp_u_rate": NAN, "d_sp_u_zero": NAN,
        "d_sp_flip_drawn": 0, "d_sp_flip_u": NAN,
    }


def state_columns(env):
    s = env.state
    cols = {k: s[k] for k in ("p", "v", "g", "h", "f", "c", "cost", "reward")}
    cols.update({k: s[k] for k in ("he", "ve", "ge", "hv", "hg", "fb", "coc", "oc")})
    cols.update({"o%d" % i: s["o"][i] for i in range(10)})
    cols.update({k: s[k] for k in ("gs_domain", "gs_sys_response", "gs_phi_idx")})
    cols["mc"] = s["MC"]
    # The setpoint generator's private fields; set by the constructor even in
    # stationary mode (where they never change).
    cols.update({"sp_rate": env._p_ch, "sp_step": env._p_step, "sp_len": env._p_steps})
    return cols


# --- one trajectory -------------------------------------------------------------------


def policy(kind, action_seed):
    """Yield (action_index, deltas) for steps 1..STEPS; index -1 = continuous."""
    rng = np.random.default_rng(action_seed)
    for t in range(1, STEPS + 1):
        if kind == "discrete" or (kind == "push_fatigue" and t > 300):
            i = int(rng.integers(0, 27))
            yield i, discrete_delta(i)
        elif kind == "push_fatigue":
            # 300 steps of (-1, +1, 0): low velocity and high gain drive both fatigue
            # latents into saturation. No draw from rng here.
            yield 7, discrete_delta(7)
        elif kind == "zero":
            yield 13, discrete_delta(13)
        elif kind == "continuous":
            yield -1, tuple(rng.uniform(-1.0, 1.0, 3))
        elif kind == "continuous_wide":
            # Wider than the action box so that the simulator's clip is exercised.
            yield -1, tuple(rng.uniform(-1.6, 1.6, 3))
        else:
            raise ValueError(kind)


def run(IDS, setpoint, stationary, kind, env_seed, action_seed):
    rows = []
    LOG.clear()
    # float setpoint: in stationary mode p is never recomputed and is printed as is.
    env = IDS(p=float(setpoint), stationary_p=stationary, inital_seed=env_seed)

    # Row 0: the constructor drew one setpoint sequence (always, even when stationary),
    # then ran a zero-action step.
    draws = empty_draws()
    draws["d_sp_newseq"] = 1
    draws["d_sp_len"], draws["d_sp_u_rate"], draws["d_sp_u_zero"] = take_sequence()
    take_step(env, draws, not stationary, newseq_possible=False)
    rows.append(dict(step=0, action_index=-1, a_v=0.0, a_g=0.0, a_h=0.0,
                     **draws, **state_columns(env)))

    for t, (index, delta) in enumerate(policy(kind, action_seed), start=1):
        delta = np.array(delta, dtype=np.float64)
        env.step(delta)
        draws = empty_draws()
        take_step(env, draws, not stationary, newseq_possible=True)
        rows.append(dict(step=t, action_index=index, a_v=delta[0], a_g=delta[1],
                         a_h=delta[2], **draws, **state_columns(env)))
    return rows


def to_csv(rows):
    lines = [",".join(name for name, _ in COLUMNS)]
    for row in rows:
        lines.append(",".join(fmt(row[name], kind) for name, kind in COLUMNS))
    return ("\n".join(lines) + "\n").encode("ascii")


# --- manifest --------------------------------------------------------------------------


def manifest(entries):
    """manifest.json as vendored: static environment facts plus per-file numbers."""
    return {
        "generator": "a generator script running the original Python IDS class of GitHub "
                     "siemens/industrialbenchmark, commit afeed69, folder "
                     "industrial_benchmark_python/",
        "python": PINNED["python"],
        "numpy": PINNED["numpy"],
        "scipy": PINNED["scipy"],
        "libc": "glibc 2.36",
        "machine": "x86_64",
        "note": "numpy float64 exp/sin/cos/pow resolved to the C library (no AVX-512 on "
                "the generating CPU)",
        "files": entries,
    }


def manifest_entry(name, setpoint, stationary, kind, env_seed, action_seed, rows, data):
    costs = [float(r["cost"]) for r in rows[1:]]
    return {
        "file": name,
        "setpoint": setpoint,
        "stationary_setpoint": stationary,
        "policy": kind,
        "env_seed": env_seed,
        "action_seed": action_seed,
        "steps": STEPS,
        "rows": len(rows),
        "sha256": hashlib.sha256(data).hexdigest(),
        "alpha_normal_draws": sum(r["d_alpha_drawn"] for r in rows[1:]),
        # Python's sequential sum, and numpy's (pairwise) mean: they differ in the
        # last digits, as in the vendored manifest.
        "sum_cost_steps_1_to_N": sum(costs),
        "mean_cost_per_step": float(np.mean(costs)),
    }


# --- the original repository's own regression test, with the recorders active ----------


def selftest(IDS, ib_python_dir):
    """Replay test_industrial_benchmark_python.py's scenario; return the max abs error.

    That test draws its actions from the same global stream as the simulator, so a
    recorder that consumed or reordered draws would show up here at once.
    """
    worst = 0.0
    np.random.seed(501)
    setpoints = [np.random.randint(1, 100) for _ in range(10)]
    for i in range(10):
        env = IDS(setpoints[i], inital_seed=1005 + i)
        states = []
        for _ in range(1000):
            env.step(2 * np.random.rand(3) - 1)
            s = env.state
            states.append([*s["o"], s["coc"], s["hg"], s["hv"], s["he"], s["gs_domain"],
                           s["gs_sys_response"], s["gs_phi_idx"], s["ge"], s["ve"],
                           s["MC"], s["c"], s["p"], s["v"], s["g"], s["h"], s["f"],
                           s["fb"], s["oc"], s["reward"]])
        ref = np.genfromtxt(os.path.join(ib_python_dir, "test_data",
                                         "markovStates%d.csv" % i), delimiter=",")
        worst = max(worst, float(np.max(np.abs(ref - np.array(states, dtype=float)))))
    LOG.clear()
    return worst


def main():
    here = os.path.dirname(os.path.abspath(__file__))
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--ib-repo", required=True,
                    help="checkout of siemens/industrialbenchmark at %s" % COMMIT)
    ap.add_argument("--out", required=True, help="folder to write the files into")
    ap.add_argument("--manifest", action="store_true", help="also write manifest.json")
    ap.add_argument("--selftest", action="store_true",
                    help="also replay the original's test_data/markovStates*.csv")
    ap.add_argument("--reference", default=os.path.join(here, "..", "industrial_benchmark"),
                    help="folder with the vendored files to compare against")
    args = ap.parse_args()

    versions = {"python": "%d.%d.%d" % sys.version_info[:3], "numpy": np.__version__}
    import scipy  # the original imports scipy.special.cbrt; report the version in use
    versions["scipy"] = scipy.__version__
    for key, want in PINNED.items():
        if versions[key] != want:
            print("warning: %s %s, the files were made with %s" % (key, versions[key], want))

    sys.path.insert(0, os.path.abspath(args.ib_repo))
    import warnings
    warnings.filterwarnings("ignore", category=DeprecationWarning)  # np.float in IDS.py
    from industrial_benchmark_python.IDS import IDS

    install_recorders()
    os.makedirs(args.out, exist_ok=True)
    try:
        with open(os.path.join(args.reference, "manifest.json")) as f:
            expected = {e["file"]: e["sha256"] for e in json.load(f)["files"]}
    except OSError:
        expected = {}

    ok = True
    entries = []
    for name, setpoint, stationary, kind, env_seed, action_seed in RUNS:
        rows = run(IDS, setpoint, stationary, kind, env_seed, action_seed)
        data = to_csv(rows)
        with open(os.path.join(args.out, name), "wb") as f:
            f.write(data)
        digest = hashlib.sha256(data).hexdigest()
        verdict = {None: "no reference", digest: "matches manifest"}.get(
            expected.get(name), "DIFFERS from manifest")
        ok &= verdict != "DIFFERS from manifest"
        print("%s  %s  %s" % (digest, name, verdict))
        entries.append(manifest_entry(name, setpoint, stationary, kind, env_seed,
                                      action_seed, rows, data))

    if args.manifest:
        text = json.dumps(manifest(entries), indent=1)
        with open(os.path.join(args.out, "manifest.json"), "w", newline="\n") as f:
            f.write(text)
        try:
            with open(os.path.join(args.reference, "manifest.json"), "rb") as f:
                same = f.read() == text.encode()
            verdict = "identical to the vendored one" if same else "DIFFERS from the vendored one"
            ok &= same
        except OSError:
            verdict = "no reference"
        print("%s  manifest.json  %s" % (hashlib.sha256(text.encode()).hexdigest(), verdict))

    if args.selftest:
        worst = selftest(IDS, os.path.join(args.ib_repo, "industrial_benchmark_python"))
        print("selftest: max |difference| to test_data/markovStates*.csv = %.3g" % worst)
        ok &= worst < 1e-12

    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())

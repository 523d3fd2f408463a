#!/usr/bin/env python3
"""Time the EFS-RL authors' EFS on their CartPole data, per head, on one thread.

A head is one action's regressor. ``imitation_learning.py`` in
github.com/hengzhe-zhang/EFS-RL fits one ``EFSRegressor`` per action on the 0/1
target "the teacher took this action", with::

    EFSRegressor(max_gens=50, method=REGRESSION, num_additions=10,
                 feature_size_limit=8, verbose=False)

and the default operators (add, sub, mul, div, plus two no-op entries, "mutate" and
"transition", that only act with range operators, which are off). This script fits
exactly that, timing ``fit`` alone, ``--repeats`` times, and prints the median and
minimum seconds per head. Every repeat reseeds as their script does
(``random.seed(0); np.random.seed(0)``, then each regressor draws its seed in its
constructor), so every repeat does the same work.

Their ``fit`` stops early once 11 generations in a row fail to improve the training
error (``max_useless_steps=10``); ``--full-generations`` turns that off so that all 50
generations run, as ours always do.

Their code is imported from ``--authors`` (a checkout or ``git archive`` of EFS-RL);
nothing of it is copied here. It runs unpatched with numpy 2.4, scipy 1.17 and
scikit-learn 1.9 (see README.md for the pinned versions).

Usage: python3 time_authors.py --authors /tmp/efs-rl [--repeats 5] [--full-generations]
"""

import os

# One thread for every BLAS/OpenMP pool: set before numpy is imported, or the pools are
# already sized to the machine.
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import pickle  # noqa: E402
import platform  # noqa: E402
import random  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402

import numpy as np  # noqa: E402

# The authors' settings, from imitation_learning.py.
SETTINGS = dict(max_gens=50, num_additions=10, feature_size_limit=8, verbose=False)
SEED = 0


def load_loadavg():
    try:
        with open("/proc/loadavg") as f:
            return " ".join(f.read().split()[:3])
    except OSError:
        return "unknown"


def import_authors(path):
    """Import EFSRegressor from the authors' tree (its modules import each other by
    top-level names, `efs.*` and `extend_functions`, so the tree's root goes on sys.path)."""
    if not os.path.isfile(os.path.join(path, "efs", "evolutionary_feature_synthesis.py")):
        sys.exit(f"{path}: not an EFS-RL tree (no efs/evolutionary_feature_synthesis.py)")
    sys.path.insert(0, os.path.abspath(path))
    from efs.evolutionary_feature_synthesis import REGRESSION, EFSRegressor

    return EFSRegressor, REGRESSION


def load_data(path):
    with open(path, "rb") as f:
        with warnings.catch_warnings():
            # The pickle names numpy.core, which numpy 2 still reads, with a warning.
            warnings.simplefilter("ignore", DeprecationWarning)
            xs, ys = pickle.load(f)
    return [np.asarray(x) for x in xs], [np.asarray(y) for y in ys]


def blas_summary():
    try:
        from threadpoolctl import threadpool_info
    except ImportError:
        return "threadpoolctl not installed"
    return "; ".join(
        f"{p.get('internal_api')} {p.get('version')} {p.get('architecture', '')} "
        f"threads={p.get('num_threads')}"
        for p in threadpool_info()
    )


def run_once(EFSRegressor, REGRESSION, xs, ys, full_generations):
    """One pass over the heads as imitation_learning.py makes it: (seconds, regressor) each."""
    random.seed(SEED)
    np.random.seed(SEED)
    out = []
    for x, y in zip(xs, ys):
        extra = dict(max_useless_steps=SETTINGS["max_gens"]) if full_generations else {}
        efs = EFSRegressor(method=REGRESSION, **SETTINGS, **extra)
        t = time.perf_counter()
        efs.fit(x, y)
        out.append((time.perf_counter() - t, efs))
    return out


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--authors", required=True, help="root of the EFS-RL tree")
    p.add_argument("--data", help="the pickle (default: AUTHORS/data/cartpole.pickle)")
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument(
        "--full-generations",
        action="store_true",
        help="run all 50 generations (no early stop after 11 without improvement)",
    )
    a = p.parse_args()
    if a.repeats < 1:
        sys.exit("--repeats must be at least 1")
    EFSRegressor, REGRESSION = import_authors(a.authors)
    # Their module silences scipy's ConstantInputWarning but not NearConstantInputWarning,
    # which pearsonr raises for some candidates; only the printing is silenced, not the work.
    from scipy import stats

    if hasattr(stats, "NearConstantInputWarning"):
        warnings.filterwarnings("ignore", category=stats.NearConstantInputWarning)
    data = a.data or os.path.join(a.authors, "data", "cartpole.pickle")
    xs, ys = load_data(data)

    print(f"python {platform.python_version()}, numpy {np.__version__}")
    print(f"BLAS: {blas_summary()}")
    print(f"data: {data}: {len(xs)} heads, {xs[0].shape[0]} rows x {xs[0].shape[1]} observations")
    print(f"settings: {SETTINGS}, full generations: {a.full_generations}")
    print(f"load average before: {load_loadavg()}")
    times = [[] for _ in xs]
    last = None
    for r in range(a.repeats):
        last = run_once(EFSRegressor, REGRESSION, xs, ys, a.full_generations)
        for h, (s, _) in enumerate(last):
            times[h].append(s)
        print(f"repeat {r + 1}/{a.repeats}: " + ", ".join(f"head {h} {s:.3f} s" for h, (s, _) in enumerate(last)))
    print(f"load average after: {load_loadavg()}")
    print()
    print("| head | generations run | train R² | median s | min s | median ms / generation |")
    print("| --- | --- | --- | --- | --- | --- |")
    for h, (_, efs) in enumerate(last):
        gens = len(efs.statistics_.generations)
        med = statistics.median(times[h])
        r2 = efs.score(xs[h], ys[h])
        print(f"| {h} | {gens} | {r2:.4f} | {med:.3f} | {min(times[h]):.3f} | {1000 * med / gens:.1f} |")


if __name__ == "__main__":
    main()

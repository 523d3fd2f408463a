#!/usr/bin/env python3
"""Records the reference values of efs-core/src/efs/stats.rs's tests.

Needs numpy, scipy and scikit-learn (not needed by CI: the values are written into the
tests). Usage: python3 efs_stats_reference.py
"""
import numpy as np
from scipy import stats
from sklearn.feature_selection import f_regression

x = np.array([1.0, 2.0, 3.0, 4.0, 5.0, 7.5])
y = np.array([0, 1, 0, 1, 1, 1.0])
F, p = f_regression(x[:, None], y)
print("f_regression F, p:", repr(float(F[0])), repr(float(p[0])))
for f, n in [(1.0, 10), (4.0, 30), (10.0, 100), (0.01, 50)]:
    print("f.sf", f, n, repr(float(stats.f.sf(f, 1, n - 2))))
X = np.c_[np.ones(5), [1, 2, 3, 4, 5.0]]
print("lstsq", np.linalg.lstsq(X, [1.1, 1.9, 3.2, 3.9, 5.3], rcond=None)[0].tolist())

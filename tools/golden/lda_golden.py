#!/usr/bin/env python3
"""The reference for `lda::fit` (tasks/gnet/tests/lda.rs): scikit-learn's LDA on a small random set.

    python3 -m venv /tmp/v && /tmp/v/bin/pip install numpy scikit-learn
    /tmp/v/bin/python tools/golden/lda_golden.py > tasks/gnet/tests/data/lda_golden.json

The shrinkage is Ledoit-Wolf's of the pooled within-class residuals
(`sklearn.covariance.ledoit_wolf_shrinkage`); with that intensity given, scikit-learn's `lsqr` solver
shrinks each class's covariance and pools them by the class priors, which is the same estimate.
"""
import json

import numpy as np
from sklearn.covariance import ledoit_wolf_shrinkage
from sklearn.discriminant_analysis import LinearDiscriminantAnalysis

rng = np.random.default_rng(7)
n, d, c = 30, 12, 3
y = np.array([i % c for i in range(n)])
# Fewer rows per class than features, as in the boxes: the covariance needs the shrinkage.
X = rng.normal(size=(n, d)) + 1.5 * rng.normal(size=(c, d))[y]
X[:, 3] = 0.6 * X[:, 1] + 0.2 * rng.normal(size=n)
X = X.round(6)  # as written below: the reference is fitted on what the test reads
means = np.array([X[y == k].mean(axis=0) for k in range(c)])
alpha = float(ledoit_wolf_shrinkage(X - means[y], assume_centered=True))
lda = LinearDiscriminantAnalysis(solver="lsqr", shrinkage=alpha).fit(X, y)
print(json.dumps({
    "x": X.tolist(),
    "y": y.tolist(),
    "classes": c,
    "shrinkage": alpha,
    "coef": lda.coef_.tolist(),
    "intercept": lda.intercept_.tolist(),
    "proba": lda.predict_proba(X[:5]).tolist(),
}))

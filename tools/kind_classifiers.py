#!/usr/bin/env python3
"""Other classifiers of a box's kind on the vectors G-Net reads, leave-one-photo-out.

    cargo run --release -p invigorate-gnet --example kind_prototypes   # with DUMP=out/boxes.jsonl
    python3 -m venv out/kind-venv && out/kind-venv/bin/pip install numpy scikit-learn
    out/kind-venv/bin/python tools/kind_classifiers.py out/boxes.jsonl

Each photo is left out with its mirror image; the classifier is fitted on the other photos' labelled
boxes (and their mirror images) and scored on the photo's own: a box's class among all, and for each
kind in the photo whether its likeliest box is of it (the nearest-prototype example's second figure).
No setting is chosen on these figures: LDA's shrinkage is Ledoit-Wolf's, fitted on the training boxes.
"""
import json
import sys
import warnings

import numpy as np
from sklearn.discriminant_analysis import LinearDiscriminantAnalysis
from sklearn.linear_model import LogisticRegression
from sklearn.neighbors import KNeighborsClassifier
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler

warnings.filterwarnings("ignore")


def lopo(make, X, y, photo, copy):
    right = total = picked = kinds = 0
    for p in sorted(set(photo)):
        train, test = photo != p, (photo == p) & ~copy
        m = make().fit(X[train], y[train])
        right += int((m.predict(X[test]) == y[test]).sum())
        total += int(test.sum())
        prob, classes = m.predict_proba(X[test]), list(m.classes_)
        for k in sorted(set(y[test])):
            if k in classes:
                best = int(np.argmax(prob[:, classes.index(k)]))
                picked += int(y[test][best] == k)
                kinds += 1
    return right, total, picked, kinds


def on_proposals(make, X, y, photo, copy, props):
    """Fitted on the labelled boxes as above; for each kind in the photo, whether its likeliest
    proposal among all the detector's (parts and background included) covers an object of it."""
    picked = kinds = 0
    for p in sorted(set(photo)):
        m = make().fit(X[photo != p], y[photo != p])
        mine = [q for q in props if q["photo"] == p and not q["copy"]]
        if not mine:
            continue
        prob, classes = m.predict_proba(np.array([q["v"] for q in mine])), list(m.classes_)
        for k in sorted(set(y[(photo == p) & ~copy])):
            if k in classes:
                best = int(np.argmax(prob[:, classes.index(k)]))
                picked += int(k in mine[best]["covers"])
                kinds += 1
    return picked, kinds


def main():
    every = [json.loads(line) for line in open(sys.argv[1])]
    rows = [r for r in every if not r.get("proposal")]
    props = [r for r in every if r.get("proposal")]
    X = np.array([r["v"] for r in rows])
    y = np.array([r["class"] for r in rows])
    photo = np.array([r["photo"] for r in rows])
    copy = np.array([r["copy"] for r in rows])
    scaled = lambda m: lambda: make_pipeline(StandardScaler(), m())
    for name, make in [
        ("LDA, Ledoit-Wolf shrinkage", scaled(lambda: LinearDiscriminantAnalysis(solver="lsqr", shrinkage="auto"))),
        ("logistic regression, C = 1", scaled(lambda: LogisticRegression(C=1.0, max_iter=2000))),
        ("5 nearest neighbours, cosine", scaled(lambda: KNeighborsClassifier(5, metric="cosine", weights="distance"))),
    ]:
        r, t, p, k = lopo(make, X, y, photo, copy)
        pp, pk = on_proposals(make, X, y, photo, copy, props) if props else (0, 0)
        print(f"| {name} | {r} ({100 * r / t:.1f}%) | {p} of {k} | {pp} of {pk} |")


if __name__ == "__main__":
    main()

#!/usr/bin/env python3
"""Other classifiers of a box's kind on the vectors G-Net reads, leave-one-photo-out.

    cargo run --release -p invigorate-gnet --example kind_prototypes   # with DUMP=out/boxes.jsonl
    python3 -m venv out/kind-venv && out/kind-venv/bin/pip install numpy scikit-learn
    out/kind-venv/bin/python tools/kind_classifiers.py out/boxes.jsonl [out/ground-eval.json]

Each photo is left out with its mirror image; the classifier is fitted on the other photos' labelled
boxes (and their mirror images) and scored on the photo's own: a box's class among all, and for each
kind the photo holds one object of, whether its likeliest box is that object (the set of `ground
eval`'s generated kind expressions, less synonyms; the nearest-prototype example's second figure).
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

# LDA's log-probability times these, added to G-Net's logit.
TEMPERATURES = [0.05, 0.2, 1.0]


def lopo(make, X, y, photo, copy):
    right = total = picked = kinds = 0
    for p in sorted(set(photo)):
        train, test = photo != p, (photo == p) & ~copy
        m = make().fit(X[train], y[train])
        right += int((m.predict(X[test]) == y[test]).sum())
        total += int(test.sum())
        prob, classes = m.predict_proba(X[test]), list(m.classes_)
        for k in sorted(set(y[test])):
            # Kinds with one object in the photo only, as `ground eval`'s kind expressions.
            if k in classes and (y[test] == k).sum() == 1:
                best = int(np.argmax(prob[:, classes.index(k)]))
                picked += int(y[test][best] == k)
                kinds += 1
    return right, total, picked, kinds


def on_proposals(make, X, y, photo, copy, props):
    """Fitted on the labelled boxes as above; for each kind the photo holds one object of, whether
    its likeliest proposal among all the detector's (parts and background included) covers it."""
    picked = kinds = 0
    for p in sorted(set(photo)):
        m = make().fit(X[photo != p], y[photo != p])
        mine = [q for q in props if q["photo"] == p and not q["copy"]]
        if not mine:
            continue
        prob, classes = m.predict_proba(np.array([q["v"] for q in mine])), list(m.classes_)
        here = y[(photo == p) & ~copy]
        for k in sorted(set(here)):
            if k in classes and (here == k).sum() == 1:
                best = int(np.argmax(prob[:, classes.index(k)]))
                picked += int(k in mine[best]["covers"])
                kinds += 1
    return picked, kinds


def fused(X, y, photo, copy, outcomes):
    """G-Net's held-out scores of the generated expressions on the labelled boxes (`ground eval
    --json`'s `generated.outcomes`) with LDA's held-out log-probability of the target's class added
    to each box's logit, times a temperature (the class named is the target's, generated from its
    label). The temperatures are what the development figure would choose among."""
    logp = {}
    for p in sorted(set(photo)):
        m = make_pipeline(StandardScaler(), LinearDiscriminantAnalysis(solver="lsqr", shrinkage="auto"))
        m.fit(X[photo != p], y[photo != p])
        test = (photo == p) & ~copy
        logp[p] = (list(m.classes_), m.predict_log_proba(X[test]), list(y[test]))
    tally = {}
    for e in outcomes:
        classes, lp, ys = logp[e["photo"]]
        scores = [min(max(s, 1e-5), 1 - 1e-5) for s, _ in e["label_scores"]]
        target = next(i for i, (_, t) in enumerate(e["label_scores"]) if t)
        k = classes.index(ys[target]) if ys[target] in classes else None
        row = tally.setdefault(e["form"], [0] * (3 + len(TEMPERATURES)))
        gnet = [np.log(s / (1 - s)) for s in scores]
        lda = [lp[i, k] if k is not None else 0.0 for i in range(len(scores))]
        row[0] += 1
        row[1] += int(np.argmax(gnet) == target)
        row[2] += int(np.argmax(lda) == target and k is not None)
        for j, t in enumerate(TEMPERATURES):
            both = [g + t * l for g, l in zip(gnet, lda)]
            row[3 + j] += int(np.argmax(both) == target)
    heads = " | ".join(f"G-Net + {t} LDA" for t in TEMPERATURES)
    print(f"\n| generated form | expressions | G-Net | LDA alone | {heads} |")
    print("|---|" + "---:|" * (3 + len(TEMPERATURES)))
    for form, row in sorted(tally.items()):
        print(f"| {form} | " + " | ".join(str(v) for v in row) + " |")
    total = [sum(r[i] for r in tally.values()) for i in range(3 + len(TEMPERATURES))]
    print("| all | " + " | ".join(str(v) for v in total) + " |")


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
    if len(sys.argv) > 2:
        fused(X, y, photo, copy, json.load(open(sys.argv[2]))["generated"]["outcomes"])


if __name__ == "__main__":
    main()

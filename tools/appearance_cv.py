#!/usr/bin/env python3
"""A box's class among the 19 from the ImageNet crop encoder's pooled vectors, leave-one-photo-out, with
the crop setting chosen inside the training photos (nested: for each held-out photo, every candidate
setting is scored by leave-one-photo-out over the other 19 photos alone, and the best is refitted on
them and tried on the held-out photo once). Also prints each setting's plain leave-one-photo-out
figure, which is the development figure and chooses nothing.

    for m in 0.0 0.1 0.3; do
      CROPS=$m PART=appearance DUMP=out/app-m$m.jsonl \\
        cargo run -p invigorate-gnet --example kind_prototypes
    done
    python3 -m venv out/kind-venv && out/kind-venv/bin/pip install numpy scikit-learn
    out/kind-venv/bin/python tools/appearance_cv.py out/app-m{0.0,0.1,0.3}.jsonl

Each dump holds the encoder's 1280 values (a square crop widened by the margin, at 224) of every
labelled box and its mirror image. The candidate settings: each margin's crop alone, the mean of all margins' vectors, and
the concatenation of the tightest and the widest. The classifier: standardised multinomial logistic
regression, C = 1 (not tuned)."""
import json
import sys
import warnings

import numpy as np
from sklearn.linear_model import LogisticRegression
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler

warnings.filterwarnings("ignore")
ENC = 1280


def load(path):
    rows = [json.loads(line) for line in open(path)]
    rows = [r for r in rows if not r.get("proposal")]
    X = np.array([r["v"] for r in rows], dtype=np.float32)
    assert X.shape[1] == ENC, f"{path}: {X.shape[1]} values a box, not the encoder's {ENC} (PART=appearance)"
    meta = [(r["photo"], r["copy"], r["class"]) for r in rows]
    return X, meta


def make():
    return make_pipeline(StandardScaler(), LogisticRegression(C=1.0, max_iter=2000))


def lopo(Z, y, photo, copy, photos):
    """Right answers over the original (not mirrored) boxes of `photos`, each left out in turn
    from the fit over `photos` alone."""
    right = 0
    for p in photos:
        train = np.isin(photo, photos) & (photo != p)
        test = (photo == p) & ~copy
        right += int((make().fit(Z[train], y[train]).predict(Z[test]) == y[test]).sum())
    return right


def main():
    paths = sys.argv[1:]
    vecs, metas = zip(*(load(p) for p in paths))
    assert all(m == metas[0] for m in metas), "the dumps list different boxes"
    photo = np.array([m[0] for m in metas[0]])
    copy = np.array([m[1] for m in metas[0]])
    y = np.array([m[2] for m in metas[0]])
    names = [p.rsplit("/", 1)[-1].removesuffix(".jsonl") for p in paths]
    settings = {n: v for n, v in zip(names, vecs)}
    settings["mean of " + ", ".join(names)] = sum(vecs) / len(vecs)
    settings[f"concat {names[0]} + {names[-1]}"] = np.hstack([vecs[0], vecs[-1]])
    photos = sorted(set(photo))
    total = int((~copy).sum())
    print(f"| setting | leave-one-photo-out (development figure) |\n|---|---:|")
    for n, Z in settings.items():
        print(f"| {n} | {lopo(Z, y, photo, copy, photos)} of {total} |", flush=True)
    right, chosen = 0, []
    for p in photos:
        inner = [q for q in photos if q != p]
        scores = {n: lopo(Z, y, photo, copy, inner) for n, Z in settings.items()}
        best = max(scores, key=lambda n: (scores[n], -list(settings).index(n)))
        chosen.append(best)
        Z = settings[best]
        train, test = photo != p, (photo == p) & ~copy
        right += int((make().fit(Z[train], y[train]).predict(Z[test]) == y[test]).sum())
        print(f"  {p}: chose {best} (inner {scores[best]}), running {right}", flush=True)
    print(f"nested (setting chosen inside the training photos): {right} of {total} ({100 * right / total:.1f}%)")
    for n in settings:
        print(f"  chosen {chosen.count(n)} of {len(photos)} times: {n}")


if __name__ == "__main__":
    main()

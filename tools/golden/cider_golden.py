"""Golden CIDEr-D scores, computed by the COCO caption evaluation (pycocoevalcap's Cider).

Run: pip install pycocoevalcap==1.2 && python3 tools/golden/cider_golden.py > tasks/language/tests/golden/cider.json
The Rust test tasks/language/tests/cider_golden.rs compares its own scores with these to 1e-9.
The sentences are made up here from a small grammar of table-top referring expressions (seeded), so
the file carries no third-party text; pycocoevalcap scores already-tokenized sentences directly.
"""
import json
import random
from importlib.metadata import version

from pycocoevalcap.cider.cider import Cider

rng = random.Random(20261216)
COLOURS = ["red", "blue", "green", "yellow", "black", "white", "brown"]
NOUNS = ["cup", "box", "knife", "remote", "banana", "apple", "bottle", "toy", "tape", "mouse"]
PLACES = ["left", "right", "middle", "front", "back"]
RELS = ["on", "under", "next to", "left of", "behind"]


def sentence():
    words = ["the"]
    r = rng.random()
    if r < 0.4:
        words.append(rng.choice(COLOURS))
    elif r < 0.6:
        words.append(rng.choice(PLACES))
    words.append(rng.choice(NOUNS))
    if rng.random() < 0.4:
        words += rng.choice(RELS).split() + ["the", rng.choice(NOUNS)]
    if rng.random() < 0.15:
        words = ["pass", "me"] + words
    return " ".join(words)


items = []
for k in range(40):
    refs = [sentence() for _ in range(rng.randint(1, 4))]
    r = rng.random()
    if r < 0.25:
        cand = refs[0]
    elif r < 0.5:
        cand = " ".join(refs[0].split()[:-1] + [rng.choice(NOUNS)])
    else:
        cand = sentence()
    items.append({"candidate": cand, "references": refs})
# Two edge cases: a one-word candidate and a long one (the length penalty).
items.append({"candidate": "cup", "references": ["the cup", "a cup"]})
items.append({"candidate": "the red cup on the box next to the knife left of the remote",
              "references": ["the red cup"]})

gts = {k: it["references"] for k, it in enumerate(items)}
res = {k: [it["candidate"]] for k, it in enumerate(items)}
mean, scores = Cider().compute_score(gts, res)
print(json.dumps({
    "made_by": "pycocoevalcap %s Cider (CIDEr-D: n=4, sigma=6)" % version("pycocoevalcap"),
    "items": items,
    "scores": [float(s) for s in scores],
    "mean": float(mean),
}, indent=1))

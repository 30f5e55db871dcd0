#!/usr/bin/env python3
"""How the leave-one-photo-out figures grow with the number of training photos (standard library only).

Each point holds every photo out in turn and trains G-Net (`ground eval`) or R-Net (`relate eval`) on
K of the others only (`--train-photos K --draw D`); K = all the others is the ordinary
leave-one-photo-out run. Points whose JSON is already in --out are not run again. The table printed
is what BENCHMARKS.md quotes, with a straight line through each figure against ln K (mean over draws)
and the K at which that line would reach the issue's target: a rough guide, not a promise.

    python3 tools/learning_curve.py --out out/curve
    python3 tools/learning_curve.py --out out/curve --sizes 5,10,15 --draws 1,2,3 --only ground
"""

import argparse
import json
import math
import os
import subprocess
import sys
from collections import defaultdict

ALL = 19  # the other photos of the 20 labelled ones

GROUND = [
    ("people's, labelled boxes", lambda j: j["labels"]["top1"] / j["labels"]["expressions"], 0.75),
    ("people's, proposals", lambda j: j["proposals"]["top1"] / j["proposals"]["expressions"], 0.65),
    ("generated, labelled boxes", lambda j: j["generated"]["labels"]["top1"] / j["generated"]["labels"]["expressions"], None),
    ("generated, proposals", lambda j: j["generated"]["proposals"]["top1"] / j["generated"]["proposals"]["expressions"], None),
]
RELATE = [
    ("pairwise accuracy", lambda j: j["pairwise_accuracy"], 0.85),
    ("related recall", lambda j: j["related_recall"], 0.75),
    ("related precision", lambda j: j["related_precision"], None),
    ("geometry only: accuracy", lambda j: j["geometry"]["pairwise_accuracy"], None),
    ("geometry only: recall", lambda j: j["geometry"]["related_recall"], None),
]


def point(binary, what, k, draw, out):
    path = os.path.join(out, f"{what}-{k}-{draw}.json")
    if not os.path.exists(path):
        cmd = [binary, what, "eval", "--json", path]
        if k < ALL:
            cmd += ["--train-photos", str(k), "--draw", str(draw)]
        print("running", " ".join(cmd), file=sys.stderr)
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    with open(path) as f:
        return json.load(f)


def line(points):
    """Least squares y = a + b ln k over (k, y)."""
    xs = [math.log(k) for k, _ in points]
    ys = [y for _, y in points]
    mx, my = sum(xs) / len(xs), sum(ys) / len(ys)
    sxx = sum((x - mx) ** 2 for x in xs)
    if sxx == 0:
        return my, 0.0
    b = sum((x - mx) * (y - my) for x, y in zip(xs, ys)) / sxx
    return my - b * mx, b


def table(what, figures, runs):
    sizes = sorted(runs)
    print(f"\n{what}: mean over draws (each draw's value in brackets)\n")
    print("| figure | " + " | ".join(f"K = {k} ({len(runs[k])} draw{'s' if len(runs[k]) > 1 else ''})" for k in sizes) + " | per ln K | K for the target |")
    print("|---|" + "---:|" * (len(sizes) + 2))
    for name, get, target in figures:
        cells, means = [], []
        for k in sizes:
            vals = [get(j) for j in runs[k]]
            m = sum(vals) / len(vals)
            means.append((k, m))
            cells.append(f"{m:.3f} ({', '.join(f'{v:.3f}' for v in vals)})" if len(vals) > 1 else f"{m:.3f}")
        a, b = line(means)
        if target is None:
            reach = ""
        elif b <= 0:
            reach = f"{target}: not on this line"
        else:
            k = math.exp(min((target - a) / b, 50.0))
            reach = f"{target}: {k:.0f}" if k <= 1000 else f"{target}: beyond 1000"
        print(f"| {name} | " + " | ".join(cells) + f" | {b:+.3f} | {reach} |")


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--binary", default="target/release/invigorate")
    p.add_argument("--out", default="out/curve")
    p.add_argument("--sizes", default="5,10,15")
    p.add_argument("--draws", default="1,2")
    p.add_argument("--only", choices=["ground", "relate"])
    a = p.parse_args()
    os.makedirs(a.out, exist_ok=True)
    sizes = [int(s) for s in a.sizes.split(",")]
    draws = [int(d) for d in a.draws.split(",")]
    if any(k < 1 or k > ALL for k in sizes):
        sys.exit(f"--sizes: each between 1 and {ALL}")
    for what, figures in (("ground", GROUND), ("relate", RELATE)):
        if a.only and a.only != what:
            continue
        runs = defaultdict(list)
        for k in sizes:
            for d in draws if k < ALL else [1]:
                runs[k].append(point(a.binary, what, k, d, a.out))
        runs[ALL].append(point(a.binary, what, ALL, 1, a.out))
        table(f"{what} eval", figures, runs)


if __name__ == "__main__":
    main()

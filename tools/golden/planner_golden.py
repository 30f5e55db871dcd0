"""Golden decisions of the original INVIGORATE planner (RSS 2021 code, AdaCompNUS/INVIGORATE master,
src/invigorate/invigorate.py, Invigorate._decision_making_pomdp) on synthetic belief states.

Run (from the repository root, with the original checked out OUTSIDE this repository):
    python3 tools/golden/planner_golden.py --invigorate /tmp/invigorate-orig \
        --out tasks/planner/tests/data/original_planner_golden.json
Needs numpy and torch from PyPI (the original planner is torch code; scipy only because the
original module imports it). tasks/planner/tests/original_golden.rs runs our planner on the same
states and compares.

Nothing of the original is copied here: this script imports the original module from the given
checkout, replaces at import time the modules its planner does not use (ROS services, the networks,
NLP, plotting, its config/log modules that write log folders), builds an `Invigorate` object without
its constructor (which waits for the ROS services and loads the KDE pickles) and sets only what the
planner reads: `belief["target_prob"]`, `belief["rel_prob"]` and the three constants its constructor
copies from the module (POLICY_TREE_MAX_DEPTH, PENALTY_FOR_ASKING, PENALTY_FOR_FAIL). Its photos and
expressions are never read.

One Python-3 shim: `_planning_with_macro` logs `"Asking Q1:{:s}".format(<python list>)`, which only
Python 2 accepts. `torch.Tensor.tolist` is wrapped so that the list it returns formats with `{:s}`
(as `str(list)`, what Python 2 printed); the wrapper also records the list of action values when
`_planning_with_macro` calls it, which is how the values are read (the function only logs them).

## The state both sides see

A state is N objects (2..6), per object a target probability p_i (the original's p_cand, our
`ObjectBelief::visual` with `answers = [1, 1]`), some objects denied by an earlier pointed "no"
(original: cand_belief [1, 0], so p_cand = 0; ours: `answers = [0, 1]`, so b(s_i = 1) = 0), and per
pair a < b the triple [a under b, a on b, none] (original rel_prob[:, a, b] = [a parent of b, a
child of b, none] with rel_prob[:, b, a] its mirror [child, parent, none], exactly as the original's
_multi_step_mrt_estimation fills it; ours `PairBelief { a, b, p }`). A parent in the original's
manipulation-relationship tree lies under its child (a leaf is what nothing lies on), so "parent" is
our "under".

The original's target distribution is an (N + 1)-vector target_prob, the last entry the virtual node
("the target is not detected: under the others"). _cal_target_prob makes it from p_cand: the mean of
s_i / sum(s) over 100,000 Bernoulli(p_cand) samples (all-zero samples count for nobody), each object's
entry clipped to [0.01, 0.99] and renormalised if the clip pushed the sum over 1, then the virtual
node gets max(0, 1 - sum). Ours (`target_distribution`) is the same expectation computed exactly,
pi_hidden = prod(1 - b_i), without that clip. So each state is run twice:

- "exact": the original planner is given target_prob = the exact expectation (computed here by
  enumerating all 2^N target sets), i.e. precisely the distribution our planner derives from the
  Belief. This compares the planners alone, on every state.
- "pipeline": the original's own _cal_target_prob (with _cal_p_cand answering p_cand) followed by
  the planner, the original end to end from p_cand. Its Monte Carlo noise is measured by repeating
  it with SEEDS torch seeds. Where the original's clip changes the distribution ("clip_binds": a
  denied object, which the clip raises to 0.01, or an exact entry within 4 standard errors of 0.01
  or 0.99) the two sides see different distributions by design; the Rust test skips those states
  for the pipeline comparison and counts them.

The virtual node's relation prior ([parent 0, child 1/3, none 2/3], removed objects [0, 0, 1]) is
the original's own (_leaf_and_desc_estimate); ours is config `hidden_relation_prior`. The original
also means to reject, at the top level, sampled graphs where nothing lies on the virtual node, but
that test is dead code: `removed` is set to [] just before `if removed is None and ...`. So its
top-level estimate for the virtual goal counts the virtual node itself as "exposed" whenever
nothing lies on it, and its macro for that goal may start with the virtual node, which
_decision_making_pomdp then returns as action index N (read by parse_action as "grasp object 0 and
continue"). Ours applies the rejection. The two estimates are related exactly: ours is the
original's column for the virtual goal divided by (1 - its virtual-node entry), i.e. conditioned on
something lying on the virtual node; "hidden_cond" records that ratio per run.

## What is recorded per state

- q: the original's action values [grasp macro of argmax target_prob, ask object 0, ..., ask N-1]
  (exact: one run, these values do not depend on the seed: the grasp value is
  -10 * (1 - max target_prob) and the tree works on target_prob alone; pipeline: mean and standard
  deviation over the seeds);
- action: the original's action index (a < N grasp object a and end, N <= a < 2N grasp object a - N
  and continue, 2N <= a < 3N ask about object a - 2N), per seed;
- leaf_desc: the top-level estimate P(a is a leaf and a descendant of goal t) that the first grasp of
  each goal's macro maximises, mean and standard deviation over the SEEDS pipeline runs and the
  exact run (the graphs do not depend on target_prob), row a, column t (goal N is
  the virtual node); hidden_cond: the virtual goal's column over the objects divided by
  (1 - leaf_desc[N][N]), mean and standard deviation; seq: per goal, the most frequent whole grasp
  sequence and how many seeds gave it.
"""
import argparse
import contextlib
import io
import itertools
import json
import math
import os
import subprocess
import sys
import types
from collections import Counter

import numpy as np

SEEDS = 8           # repetitions of the original per state (Monte Carlo noise estimate)
STATES_PER_N = 60   # N = 2..6
GEN_SEED = 20261213


# ---------------------------------------------------------------- loading the original

class _Unused:
    """Stand-in for the ROS clients, detectors and NLP models: the planner never touches them."""

    def __init__(self, *args, **kwargs):
        pass


def _stub(name, **attrs):
    m = types.ModuleType(name)
    m.__dict__.update(attrs)
    sys.modules[name] = m
    return m


class _Py2FormatList(list):
    """A list that formats with '{:s}' as Python 2 did (see the module docstring)."""

    def __format__(self, spec):
        return format(str(list(self)), spec)

    def __getitem__(self, k):
        r = list.__getitem__(self, k)
        return _Py2FormatList(r) if isinstance(k, slice) else r


CAPTURED = {}


def load_original(checkout):
    src = os.path.join(checkout, "src")
    if not os.path.exists(os.path.join(src, "invigorate", "invigorate.py")):
        sys.exit(f"{checkout}: no src/invigorate/invigorate.py (pass the original checkout)")
    sys.path.insert(0, src)
    _stub("torchvision")
    _stub("torchvision.ops", nms=None)
    _stub("matplotlib")
    _stub("matplotlib.pyplot")
    _stub("nltk")
    _stub("stanza")
    _stub("libraries.data_viewer")
    _stub("libraries.data_viewer.data_viewer", DataViewer=_Unused)
    _stub("libraries.density_estimator.density_estimator",
          object_belief=_Unused, gaussian_kde=_Unused, relation_belief=_Unused)
    _stub("invigorate_msgs")
    _stub("invigorate_msgs.srv", ObjectDetection=_Unused, VmrDetection=_Unused, VLBert=_Unused)
    _stub("libraries.ros_clients")
    for mod, cls in [("detectron2_client", "Detectron2Client"), ("vmrn_client", "VMRNClient"),
                     ("vilbert_client", "VilbertClient"), ("mattnet_client", "MAttNetClient")]:
        _stub("libraries.ros_clients." + mod, **{cls: _Unused})
    _stub("config")
    _stub("config.config", NLP_SERVER="nltk", CLASSES=[], KDE_MODEL_PATH="", PYTHON_VERSION="3")
    _stub("libraries.utils")
    _stub("libraries.utils.log", LOGGER_NAME="invigorate_logger")

    import torch
    torch.set_num_threads(1)
    tolist = torch.Tensor.tolist

    def tolist_py2(self):
        r = tolist(self)
        if sys._getframe(1).f_code.co_name == "_planning_with_macro":
            CAPTURED["q"] = list(r)
        return _Py2FormatList(r) if isinstance(r, list) else r

    torch.Tensor.tolist = tolist_py2
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        import invigorate.invigorate as inv
    return inv, torch


class Original:
    def __init__(self, inv, torch):
        self.inv = inv
        self.torch = torch
        self.o = inv.Invigorate.__new__(inv.Invigorate)
        self.o._policy_tree_max_depth = inv.POLICY_TREE_MAX_DEPTH
        self.o._penalty_for_asking = inv.PENALTY_FOR_ASKING
        self.o._penalty_for_fail = inv.PENALTY_FOR_FAIL
        self.rec = {}
        planning = self.o._planning_with_macro
        leaf_desc = self.o._get_leaf_desc_prob_from_rel_mat

        def planning_rec(infos):
            a, macros = planning(infos)
            self.rec["a_macro"] = a
            self.rec["macros"] = macros
            return a, macros

        def leaf_desc_rec(rel, *args, **kwargs):
            out = leaf_desc(rel, *args, **kwargs)
            self.rec["leaf_desc"] = out[0].copy()
            return out

        self.o._planning_with_macro = planning_rec
        self.o._get_leaf_desc_prob_from_rel_mat = leaf_desc_rec

    def target_prob(self, p_cand, seed):
        """The original's _cal_target_prob on the given p_cand."""
        self.o._cal_p_cand = lambda: np.asarray(p_cand, dtype=np.float64)
        self.torch.manual_seed(seed)
        return np.asarray(self.o._cal_target_prob(), dtype=np.float64)

    def decide(self, target_prob, rel_prob, seed):
        self.o.belief = {"target_prob": np.asarray(target_prob, dtype=np.float64),
                         "rel_prob": rel_prob}
        self.rec = {}
        CAPTURED.clear()
        self.torch.manual_seed(seed)
        with contextlib.redirect_stdout(io.StringIO()):
            action = int(self.o._decision_making_pomdp())
        n = rel_prob.shape[1]
        seqs = [[int(x) for x in self.rec["macros"][t]["seq"]] for t in range(n + 1)]
        return {
            "action": action,
            "q": [float(v) for v in CAPTURED["q"]],
            "leaf_desc": np.asarray(self.rec["leaf_desc"], dtype=np.float64),
            "seqs": seqs,
        }


# ---------------------------------------------------------------- states

def exact_targets(p):
    """E[s_i / sum(s)] for independent s_i ~ Bernoulli(p_i), and P(no s_i = 1), by enumeration."""
    n = len(p)
    out = [0.0] * (n + 1)
    for s in itertools.product([0, 1], repeat=n):
        w = 1.0
        for si, pi in zip(s, p):
            w *= pi if si else 1.0 - pi
        k = sum(s)
        if k == 0:
            out[n] += w
        else:
            for i in range(n):
                if s[i]:
                    out[i] += w / k
    return out


def draw_p(rng):
    u = rng.random()
    if u < 0.25:
        return float(rng.uniform(0.01, 0.2))   # unlikely
    if u < 0.75:
        return float(rng.uniform(0.2, 0.8))    # ambiguous
    return float(rng.uniform(0.8, 0.99))       # likely


def draw_relation(rng):
    u = rng.random()
    if u < 0.35:    # probably unrelated
        none = rng.uniform(0.7, 0.98)
        x = rng.random()
        return [(1 - none) * x, (1 - none) * (1 - x), none]
    if u < 0.65:    # a confident stacking, either way
        k = int(rng.integers(0, 2))
        hi = rng.uniform(0.6, 0.95)
        rest = 1 - hi
        x = rng.random()
        r = [0.0, 0.0, 0.0]
        r[k] = hi
        r[1 - k] = rest * x
        r[2] = rest * (1 - x)
        return r
    if u < 0.72:    # certain: no relation / on / under
        return [[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]][int(rng.integers(0, 3))]
    return list(rng.dirichlet([1.0, 1.0, 1.0]))


def make_states(per_n):
    rng = np.random.default_rng(GEN_SEED)
    states = []
    for n in range(2, 7):
        for k in range(per_n):
            if k < 6:
                # every object unlikely: the virtual node tends to be the most likely goal
                p = [float(rng.uniform(0.01, 0.25)) for _ in range(n)]
            else:
                p = [draw_p(rng) for _ in range(n)]
            denied = [False] * n
            if n >= 3 and k % 7 == 3:
                denied[int(rng.integers(0, n))] = True
            rels = []
            for a in range(n):
                for b in range(a + 1, n):
                    r = np.asarray(draw_relation(rng), dtype=np.float64)
                    r = r / r.sum()
                    rels.append({"a": a, "b": b, "p": [float(x) for x in r]})
            states.append({"n": n, "p": p, "denied": denied, "relations": rels})
    return states


def rel_prob_matrix(n, rels):
    m = np.zeros((3, n, n))
    for r in rels:
        a, b, p = r["a"], r["b"], r["p"]
        m[:, a, b] = p
        m[:, b, a] = [p[1], p[0], p[2]]
    return m


def clip_binds(p_eff, exact):
    if any(q == 0.0 or q == 1.0 for q in p_eff):
        return True
    for t in exact[:-1]:
        se = math.sqrt(max(t * (1 - t), 0.0) / 100000.0)
        if t <= 0.01 + 4 * se or t >= 0.99 - 4 * se:
            return True
    return False


def torch_seed(state, run):
    """Independent torch seeds. Consecutive integers are not: torch.manual_seed(s), (s + 1), ...
    gave visibly correlated graph samples (state 193: 8 runs 0.647..0.678 around a true 0.626
    whose single-run spread is 0.026), which hid the Monte Carlo noise this file measures."""
    return int(np.random.SeedSequence([GEN_SEED, state, run]).generate_state(1, dtype=np.uint32)[0])


def r6(x):
    return float(f"{x:.6g}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--invigorate", required=True, help="checkout of AdaCompNUS/INVIGORATE")
    ap.add_argument("--out", required=True, help="golden JSON to write")
    ap.add_argument("--states-per-n", type=int, default=STATES_PER_N)
    ap.add_argument("--commit", help="the checkout's commit, when it is not a git work tree")
    args = ap.parse_args()

    inv, torch = load_original(args.invigorate)
    orig = Original(inv, torch)
    commit = args.commit
    if commit is None:
        try:
            commit = subprocess.run(["git", "-C", args.invigorate, "rev-parse", "HEAD"],
                                    capture_output=True, text=True).stdout.strip() or None
        except OSError:
            pass

    states = make_states(args.states_per_n)
    out_states = []
    for k, s in enumerate(states):
        n = s["n"]
        p_eff = [0.0 if d else p for p, d in zip(s["p"], s["denied"])]
        exact = exact_targets(p_eff)
        rel = rel_prob_matrix(n, s["relations"])

        ex = orig.decide(exact, rel, seed=torch_seed(k, SEEDS))
        runs, tps = [], []
        for j in range(SEEDS):
            seed = torch_seed(k, j)
            tp = orig.target_prob(p_eff, seed)
            tps.append(tp)
            runs.append(orig.decide(tp, rel, seed))
        q = np.array([r["q"] for r in runs])
        tp = np.array(tps)
        ld = np.array([r["leaf_desc"] for r in runs + [ex]])
        hc = np.array([m[:n, n] / max(1.0 - m[n, n], 1e-300) for m in ld])
        seqs = []
        for t in range(n + 1):
            c = Counter(tuple(r["seqs"][t]) for r in runs + [ex])
            seq, cnt = c.most_common(1)[0]
            seqs.append({"seq": list(seq), "count": cnt})
        out_states.append({
            "id": k,
            "n": n,
            "p": s["p"],
            "denied": s["denied"],
            "relations": s["relations"],
            "target_exact": exact,
            "clip_binds": clip_binds(p_eff, exact),
            "exact": {"q": ex["q"], "action": ex["action"]},
            "pipeline": {
                "target_prob_mean": [float(x) for x in tp.mean(0)],
                "target_prob_std": [r6(x) for x in tp.std(0, ddof=1)],
                "q_mean": [float(x) for x in q.mean(0)],
                "q_std": [r6(x) for x in q.std(0, ddof=1)],
                "actions": [r["action"] for r in runs],
            },
            "leaf_desc_mean": [[r6(x) for x in row] for row in ld.mean(0)],
            "leaf_desc_std": [[r6(x) for x in row] for row in ld.std(0, ddof=1)],
            "hidden_cond_mean": [r6(x) for x in hc.mean(0)],
            "hidden_cond_std": [r6(x) for x in hc.std(0, ddof=1)],
            "first_grasps": [[int(np.argmax(m[:, t])) for m in ld] for t in range(n + 1)],
            "seq": seqs,
        })
        print(f"state {k + 1}/{len(states)} n={n} exact action {ex['action']} q {ex['q']}",
              file=sys.stderr, flush=True)

    golden = {
        "generator": "tools/golden/planner_golden.py",
        "original": {
            "repository": "AdaCompNUS/INVIGORATE",
            "commit": commit,
            "function": "src/invigorate/invigorate.py Invigorate._decision_making_pomdp",
            "POLICY_TREE_MAX_DEPTH": inv.POLICY_TREE_MAX_DEPTH,
            "PENALTY_FOR_ASKING": inv.PENALTY_FOR_ASKING,
            "PENALTY_FOR_FAIL": inv.PENALTY_FOR_FAIL,
            "graph_samples": 1000,
            "target_samples": 100000,
            "torch": torch.__version__,
            "numpy": np.__version__,
            "python": sys.version.split()[0],
        },
        "seeds_per_state": SEEDS,
        "states": out_states,
    }
    with open(args.out, "w") as f:
        f.write("{\n")
        for key in ["generator", "original", "seeds_per_state"]:
            f.write(f"{json.dumps(key)}: {json.dumps(golden[key])},\n")
        f.write('"states": [\n')
        f.write(",\n".join(json.dumps(s, separators=(",", ":")) for s in out_states))
        f.write("\n]\n}\n")


if __name__ == "__main__":
    main()

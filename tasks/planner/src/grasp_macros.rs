//! Grasp macros by Monte Carlo over blocking graphs.
//!
//! Each sample draws every pair's relation from its belief (and each object's relation to the hidden
//! node from the configured prior), keeps acyclic graphs, and records which objects are exposed (nothing
//! lies on them) and block a goal (lie on it, transitively). A goal-directed macro repeatedly grasps the
//! object most likely to be exposed and blocking its goal until it grasps the goal; the clearing macro
//! does the same for the hidden node. Nodes 0..n are the belief's objects in id order, node n is hidden.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::belief::Belief;

/// Sampled blocking graphs, stored as "what lies directly on node i" bit masks.
pub struct GraphSamples {
    nodes: usize,
    /// `samples * nodes` masks.
    on_top: Vec<u64>,
}

/// P(object a is exposed and blocks the goal, or is the goal itself and exposed), per candidate object.
#[derive(Clone, Debug, PartialEq)]
pub struct Exposure {
    pub p: Vec<f64>,
    /// Samples that were acyclic (and, for the hidden goal at the top level, had something on it).
    pub accepted: usize,
}

impl GraphSamples {
    pub fn draw(belief: &Belief, hidden_prior: [f64; 3], samples: usize, seed: u64) -> Self {
        let p: Vec<[f64; 3]> = belief.relations.iter().map(|r| r.p).collect();
        // hidden_prior = [i under hidden (0 by construction), i on hidden, none]
        let on_hidden = vec![hidden_prior[1]; belief.objects.len()];
        Self::draw_with(belief, &p, &on_hidden, samples, seed)
    }

    /// As `draw`, each pair of `belief.relations` drawn from `relations` (same order) instead, and
    /// object i lying on the hidden node with probability `on_hidden[i]`.
    pub fn draw_with(
        belief: &Belief,
        relations: &[[f64; 3]],
        on_hidden: &[f64],
        samples: usize,
        seed: u64,
    ) -> Self {
        assert_eq!(relations.len(), belief.relations.len(), "one per pair");
        let n = belief.objects.len();
        assert_eq!(on_hidden.len(), n, "one per object");
        let nodes = n + 1;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut on_top = vec![0u64; samples * nodes];
        // Thresholds on a uniform u32: below t0 "a under b", below t1 "a on b", else none.
        let threshold = |p: f64| (p.clamp(0.0, 1.0) * 4_294_967_296.0).min(4_294_967_295.0) as u64;
        let pairs: Vec<(usize, usize, u64, u64)> = belief
            .relations
            .iter()
            .zip(relations)
            .map(|(r, p)| {
                (
                    belief.index_of(r.a).expect("valid belief"),
                    belief.index_of(r.b).expect("valid belief"),
                    threshold(p[0]),
                    threshold(p[0] + p[1]),
                )
            })
            .filter(|&(_, _, t0, t1)| t1 > 0 || t0 > 0)
            .collect();
        let hidden_on: Vec<u64> = on_hidden.iter().map(|&p| threshold(p)).collect();
        // One block of uniform u32 per sample, drawn in bulk: pairs first, then the hidden-node edges.
        let mut u = vec![0u32; pairs.len() + n];
        for s in 0..samples {
            rng.fill(&mut u[..]);
            let g = &mut on_top[s * nodes..(s + 1) * nodes];
            for (&(a, b, t0, t1), &v) in pairs.iter().zip(&u) {
                let v = v as u64;
                g[a] |= ((v < t0) as u64) << b;
                g[b] |= ((v >= t0 && v < t1) as u64) << a;
            }
            for (i, (&v, &t)) in u[pairs.len()..].iter().zip(&hidden_on).enumerate() {
                g[n] |= (((v as u64) < t) as u64) << i;
            }
        }
        GraphSamples { nodes, on_top }
    }

    /// One fixed graph (`on_top[i]`: what lies directly on node i; node n is hidden).
    pub fn from_masks(n: usize, on_top: Vec<u64>) -> Self {
        assert_eq!(on_top.len(), n + 1, "one mask per node");
        GraphSamples {
            nodes: n + 1,
            on_top,
        }
    }

    pub fn objects(&self) -> usize {
        self.nodes - 1
    }

    pub fn len(&self) -> usize {
        self.on_top.len() / self.nodes
    }

    pub fn is_empty(&self) -> bool {
        self.on_top.is_empty()
    }

    /// Exposure estimates for every goal (objects, then hidden) with the `removed` objects taken away.
    pub fn exposure(&self, removed: u64) -> Vec<Exposure> {
        self.count(removed, None)
    }

    /// The exposure estimate of goal `t` alone (as `exposure(removed)[t]`, without counting the others).
    pub fn exposure_of(&self, removed: u64, t: usize) -> Exposure {
        self.count(removed, Some(t)).swap_remove(t)
    }

    /// `exposure`, counted for every goal or for `only` that one (the others left empty).
    fn count(&self, removed: u64, only: Option<usize>) -> Vec<Exposure> {
        let n = self.objects();
        let nodes = self.nodes;
        let mut counts = vec![0u32; nodes * n];
        let mut accepted = vec![0usize; nodes];
        let mut desc = vec![0u64; nodes];
        let object_mask: u64 = if n == 64 { u64::MAX } else { (1u64 << n) - 1 };
        let alive = object_mask & !removed;
        for g in self.on_top.chunks_exact(nodes) {
            if !descendants(g, alive, n, &mut desc) {
                continue;
            }
            let exposed = (0..n)
                .filter(|&i| alive >> i & 1 == 1 && g[i] & alive == 0)
                .fold(0u64, |m, i| m | 1 << i);
            for t in only.map_or(0..nodes, |t| t..t + 1) {
                if t == n && removed == 0 && desc[n] == 0 {
                    continue; // at the top level the hidden target must lie under something
                }
                let goal = if t < n { 1u64 << t } else { 0 };
                if t < n && alive & goal == 0 {
                    continue;
                }
                accepted[t] += 1;
                let mut m = exposed & (desc[t] | goal);
                while m != 0 {
                    let a = m.trailing_zeros() as usize;
                    counts[t * n + a] += 1;
                    m &= m - 1;
                }
            }
        }
        (0..nodes)
            .map(|t| Exposure {
                p: counts[t * n..(t + 1) * n]
                    .iter()
                    .map(|&c| {
                        if accepted[t] == 0 {
                            0.0
                        } else {
                            c as f64 / accepted[t] as f64
                        }
                    })
                    .collect(),
                accepted: accepted[t],
            })
            .collect()
    }

    /// The grasp sequence of the macro for goal `t` (an object index, or `objects()` for the clearing
    /// macro): ends with the goal, or when nothing is left for the clearing macro.
    pub fn sequence(&self, t: usize) -> Vec<usize> {
        let n = self.objects();
        let mut removed = 0u64;
        let mut out = Vec::new();
        while out.len() < n {
            let e = self.exposure_of(removed, t);
            let a = first_grasp(&e, t, n, removed);
            out.push(a);
            if a == t {
                break;
            }
            removed |= 1 << a;
        }
        out
    }
}

/// The argmax of the exposure estimate. Ties go to the goal itself, then to the lowest index; without
/// evidence (all estimates 0) a goal-directed macro grasps its goal and the clearing macro the first
/// object still there.
pub fn first_grasp(e: &Exposure, t: usize, n: usize, removed: u64) -> usize {
    let mut best: Option<usize> = None;
    for a in 0..n {
        if removed >> a & 1 == 1 || e.p[a] <= 0.0 {
            continue;
        }
        best = match best {
            None => Some(a),
            Some(b) if e.p[a] > e.p[b] || (e.p[a] == e.p[b] && a == t) => Some(a),
            keep => keep,
        };
    }
    best.unwrap_or_else(|| {
        if t < n {
            t
        } else {
            (0..n).find(|&a| removed >> a & 1 == 0).unwrap_or(0)
        }
    })
}

/// Fills `desc[i]` with everything lying (transitively) on node i among `alive` objects plus the hidden
/// node. Returns false when the graph has a cycle. Bit-parallel Warshall closure: branch-free, which on
/// these small graphs beats a depth-first walk.
fn descendants(g: &[u64], alive: u64, n: usize, desc: &mut [u64]) -> bool {
    let nodes = n + 1;
    for i in 0..nodes {
        desc[i] = g[i] & alive;
    }
    for k in 0..nodes {
        let dk = desc[k];
        if dk == 0 {
            continue; // nothing lies on k: it adds nothing to anyone
        }
        for d in desc[..nodes].iter_mut() {
            *d |= dk & 0u64.wrapping_sub(*d >> k & 1);
        }
    }
    (0..nodes).all(|i| desc[i] >> i & 1 == 0 || (alive | 1 << n) >> i & 1 == 0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::belief::{ObjectBelief, PairBelief};

    fn belief(n: u32, rels: &[(u32, u32, [f64; 3])]) -> Belief {
        let objects = (0..n)
            .map(|id| ObjectBelief {
                id,
                visual: 0.5,
                answers: [1.0, 1.0],
                last_score: None,
            })
            .collect();
        let mut relations = vec![];
        for a in 0..n {
            for b in a + 1..n {
                let p = rels
                    .iter()
                    .find(|r| r.0 == a && r.1 == b)
                    .map(|r| r.2)
                    .unwrap_or([0.0, 0.0, 1.0]);
                relations.push(PairBelief {
                    a,
                    b,
                    p,
                    last_scores: None,
                });
            }
        }
        Belief {
            objects,
            relations,
            ..Default::default()
        }
    }

    const HIDDEN: [f64; 3] = [0.0, 1.0 / 3.0, 2.0 / 3.0];

    #[test]
    fn certain_stack_is_unstacked_from_the_top() {
        // 0 under 1, 1 under 2: grasp 2, then 1, then 0.
        let b = belief(3, &[(0, 1, [1.0, 0.0, 0.0]), (1, 2, [1.0, 0.0, 0.0])]);
        let g = GraphSamples::draw(&b, HIDDEN, 200, 1);
        assert_eq!(g.sequence(0), vec![2, 1, 0]);
        assert_eq!(g.sequence(2), vec![2]);
        let e = g.exposure(0);
        assert_eq!(e[0].p, vec![0.0, 0.0, 1.0]);
    }

    #[test]
    fn cycles_are_rejected() {
        // 0 under 1 always; 1 under 0 impossible with the same pair, so build a 3-cycle 0<1<2<0.
        let b = belief(
            3,
            &[
                (0, 1, [1.0, 0.0, 0.0]),
                (1, 2, [1.0, 0.0, 0.0]),
                (0, 2, [0.5, 0.0, 0.5]), // 0 under 2 closes no cycle; "0 on 2" would
            ],
        );
        let g = GraphSamples::draw(&b, HIDDEN, 500, 2);
        assert_eq!(g.exposure(0)[0].accepted, 500);
        let c = belief(
            3,
            &[
                (0, 1, [1.0, 0.0, 0.0]),
                (1, 2, [1.0, 0.0, 0.0]),
                (0, 2, [0.0, 0.5, 0.5]), // 0 on 2 closes the cycle half the time
            ],
        );
        let g = GraphSamples::draw(&c, HIDDEN, 2000, 2);
        let acc = g.exposure(0)[0].accepted;
        assert!((900..1100).contains(&acc), "{acc}");
    }

    /// The estimate agrees with exact enumeration of all graphs of a three-object scene.
    #[test]
    fn agrees_with_exact_enumeration() {
        let rels = [
            (0, 1, [0.6, 0.1, 0.3]),
            (0, 2, [0.2, 0.3, 0.5]),
            (1, 2, [0.4, 0.4, 0.2]),
        ];
        let b = belief(3, &rels);
        let samples = 40_000;
        let g = GraphSamples::draw(&b, HIDDEN, samples, 9);
        let est = g.exposure(0);

        // Exact: enumerate 27 pair outcomes x 8 hidden-edge outcomes.
        let n = 3;
        let mut num = [[0.0f64; 3]; 4];
        let mut den = [0.0f64; 4];
        for code in 0..27 {
            let mut gr = [0u64; 4];
            let mut w = 1.0;
            let mut c = code;
            for &(a, bb, p) in &rels {
                let k = c % 3;
                c /= 3;
                w *= p[k];
                match k {
                    0 => gr[a as usize] |= 1 << bb,
                    1 => gr[bb as usize] |= 1 << a,
                    _ => {}
                }
            }
            for h in 0..8u64 {
                let mut g2 = gr;
                let mut w2 = w;
                for i in 0..3 {
                    if h >> i & 1 == 1 {
                        g2[3] |= 1 << i;
                        w2 *= HIDDEN[1];
                    } else {
                        w2 *= HIDDEN[2];
                    }
                }
                let mut d = [0u64; 4];
                if !descendants(&g2, 0b111, n, &mut d) {
                    continue;
                }
                for t in 0..4 {
                    if t == 3 && d[3] == 0 {
                        continue;
                    }
                    den[t] += w2;
                    let goal = if t < 3 { 1 << t } else { 0 };
                    for a in 0..3 {
                        if g2[a] & 0b111 == 0 && (d[t] | goal) >> a & 1 == 1 {
                            num[t][a] += w2;
                        }
                    }
                }
            }
        }
        for t in 0..4 {
            for a in 0..3 {
                let exact = num[t][a] / den[t];
                let se = (exact * (1.0 - exact) / est[t].accepted as f64).sqrt();
                assert!(
                    (est[t].p[a] - exact).abs() <= 4.0 * se + 1e-12,
                    "goal {t} object {a}: {} vs exact {exact}",
                    est[t].p[a]
                );
            }
        }
    }

    #[test]
    fn same_seed_same_samples() {
        let b = belief(4, &[(0, 1, [0.3, 0.3, 0.4]), (2, 3, [0.5, 0.2, 0.3])]);
        let a = GraphSamples::draw(&b, HIDDEN, 300, 5);
        let c = GraphSamples::draw(&b, HIDDEN, 300, 5);
        assert_eq!(a.on_top, c.on_top);
    }
}

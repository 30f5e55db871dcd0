//! Policy tree search over questions (the paper's "POMDP Planning" section).
//!
//! The tree works on the target distribution pi (objects then the hidden node). A grasp macro ends the
//! episode, so every node's grasp value is the best macro's expected reward, `fail * (1 - max pi)`: the
//! paper's grasp reward -10 + 10/sum(s) in expectation is exactly -10 * (1 - pi_i). A question about
//! object i, understood by the person as object j with probability m_j (one-hot when pointing), is
//! answered "yes" with probability sum_j m_j pi_j; the answer re-weights pi by m or by 1 - m.
//! An open question ("Which one do you mean?") is answered by a description that, re-grounded with
//! the request, singles out the target with the measured probability `resolves` (pi becomes one-hot)
//! and otherwise says nothing new (pi stays); it is asked at most once along a path of the tree.

/// One question the tree may ask.
#[derive(Clone, Debug)]
pub struct AskOption {
    /// Index of the asked object.
    pub object: usize,
    /// Interpretation over the objects and the hidden node (the hidden entry is 0).
    pub m: Vec<f64>,
    /// Reward of asking it (negative).
    pub reward: f64,
    /// One-hot m: the "yes" branch is certain and needs no recursion.
    pub pointed: bool,
}

/// The open question the tree may ask.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OpenOption {
    /// Reward of asking it (negative).
    pub reward: f64,
    /// P(the description given in answer singles out the target).
    pub resolves: f64,
}

pub struct TreeSearch<'a> {
    pub asks: &'a [AskOption],
    /// None: no open question may be asked.
    pub open: Option<OpenOption>,
    pub fail_reward: f64,
    pub leaf_tolerance: f64,
}

impl TreeSearch<'_> {
    /// Expected reward of the best grasp macro under pi.
    pub fn grasp_value(&self, pi: &[f64]) -> f64 {
        self.fail_reward * (1.0 - max(pi))
    }

    /// Optimal value with `depth` questions still allowed.
    pub fn value(&self, pi: &[f64], depth: usize) -> f64 {
        self.value_with(pi, depth, self.open.is_some())
    }

    fn value_with(&self, pi: &[f64], depth: usize, open: bool) -> f64 {
        let g = self.grasp_value(pi);
        if depth == 0 || max(pi) >= 1.0 - self.leaf_tolerance {
            return g;
        }
        let mut best = g;
        for a in self.asks {
            best = best.max(self.ask_value_with(pi, a, depth, open));
        }
        if let (true, Some(o)) = (open, self.open) {
            best = best.max(self.open_value_of(pi, o, depth));
        }
        best
    }

    /// Q(ask a) with `depth` questions allowed including this one.
    pub fn ask_value(&self, pi: &[f64], a: &AskOption, depth: usize) -> f64 {
        self.ask_value_with(pi, a, depth, self.open.is_some())
    }

    /// Q(open question) with `depth` questions allowed including this one; None when none may be asked.
    pub fn open_value(&self, pi: &[f64], depth: usize) -> Option<f64> {
        self.open.map(|o| self.open_value_of(pi, o, depth))
    }

    fn open_value_of(&self, pi: &[f64], o: OpenOption, depth: usize) -> f64 {
        debug_assert!(depth >= 1);
        // Resolved: a one-hot leaf (grasp value 0). Not: pi as it was, no second open question.
        o.reward
            + o.resolves * self.grasp_value(&[1.0])
            + (1.0 - o.resolves) * self.value_with(pi, depth - 1, false)
    }

    fn ask_value_with(&self, pi: &[f64], a: &AskOption, depth: usize, open: bool) -> f64 {
        debug_assert!(depth >= 1);
        let p_yes: f64 = a.m.iter().zip(pi).map(|(m, p)| m * p).sum();
        let mut v = a.reward;
        if p_yes > 0.0 {
            let yes_value = if a.pointed {
                // pi collapses onto the asked object: a one-hot leaf, grasp value fail * 0.
                self.grasp_value(&[1.0])
            } else {
                let post: Vec<f64> = a.m.iter().zip(pi).map(|(m, p)| m * p / p_yes).collect();
                self.value_with(&post, depth - 1, open)
            };
            v += p_yes * yes_value;
        }
        let p_no = 1.0 - p_yes;
        if p_no > 1e-15 {
            let post: Vec<f64> =
                a.m.iter()
                    .zip(pi)
                    .map(|(m, p)| (1.0 - m) * p / p_no)
                    .collect();
            v += p_no * self.value_with(&post, depth - 1, open);
        }
        v
    }
}

fn max(v: &[f64]) -> f64 {
    v.iter().cloned().fold(0.0, f64::max)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pointed(n: usize) -> Vec<AskOption> {
        (0..n)
            .map(|i| {
                let mut m = vec![0.0; n + 1];
                m[i] = 1.0;
                AskOption {
                    object: i,
                    m,
                    reward: -2.0,
                    pointed: true,
                }
            })
            .collect()
    }

    #[test]
    fn hand_computed_two_candidates() {
        let asks = pointed(2);
        let t = TreeSearch {
            asks: &asks,
            open: None,
            fail_reward: -10.0,
            leaf_tolerance: 1e-2,
        };
        let pi = [0.5, 0.5, 0.0];
        // Ask 0: -2 + 0.5 * 0 + 0.5 * V([0, 1, 0]) = -2.
        assert!((t.ask_value(&pi, &asks[0], 3) + 2.0).abs() < 1e-12);
        assert!((t.grasp_value(&pi) + 5.0).abs() < 1e-12);
        assert!((t.value(&pi, 3) + 2.0).abs() < 1e-12);
    }

    #[test]
    fn three_way_needs_two_questions_in_the_worst_case() {
        let asks = pointed(3);
        let t = TreeSearch {
            asks: &asks,
            open: None,
            fail_reward: -10.0,
            leaf_tolerance: 1e-2,
        };
        let pi = [1.0 / 3.0; 3];
        let pi = [pi[0], pi[1], pi[2], 0.0];
        // Ask 0: -2 + 2/3 * V([0, .5, .5]) = -2 + 2/3 * (-2) = -10/3.
        assert!((t.value(&pi, 3) + 10.0 / 3.0).abs() < 1e-12);
        // With one question allowed: -2 + 2/3 * (-5) = -16/3, still better than grasping (-20/3).
        assert!((t.value(&pi, 1) + 16.0 / 3.0).abs() < 1e-12);
    }

    #[test]
    fn an_open_question_beats_pointing_when_the_belief_is_spread_thin() {
        // Ten equally likely objects (and no hidden mass), depth 2, fail -10, questions -2.
        let asks = pointed(10);
        let mut pi = vec![0.1; 10];
        pi.push(0.0);
        let closed = TreeSearch {
            asks: &asks,
            open: None,
            fail_reward: -10.0,
            leaf_tolerance: 1e-2,
        };
        // Grasp: -9. Pointing at one with one question left: -2 + 0.9 * (-10 * 8/9) = -10, so
        // V(9 left, 1) = -80/9 and a first pointed question is worth -2 + 0.9 * (-80/9) = -10.
        assert!((closed.grasp_value(&pi) + 9.0).abs() < 1e-12);
        assert!((closed.ask_value(&pi, &asks[0], 2) + 10.0).abs() < 1e-12);
        assert!((closed.value(&pi, 2) + 9.0).abs() < 1e-12);
        assert_eq!(closed.open_value(&pi, 2), None);
        let open = TreeSearch {
            open: Some(OpenOption {
                reward: -2.0,
                resolves: 0.5,
            }),
            ..closed
        };
        // Open first: -2 + 0.5 * 0 + 0.5 * V(pi, 1 question, no second open one) = -2 + 0.5 * (-9).
        assert!((open.open_value(&pi, 2).unwrap() + 6.5).abs() < 1e-12);
        assert!((open.value(&pi, 2) + 6.5).abs() < 1e-12);
        // A pointed question first, then the open one: -2 + 0.9 * (-2 + 0.5 * (-80/9)).
        let then_open = -2.0 + 0.9 * (-2.0 + 0.5 * (-80.0 / 9.0));
        assert!((open.ask_value(&pi, &asks[0], 2) - then_open).abs() < 1e-12);
        // With one object at 0.9 nothing is worth asking.
        let mut sure = vec![0.9];
        sure.extend(vec![0.1 / 9.0; 9]);
        sure.push(0.0);
        assert!((open.value(&sure, 2) - open.grasp_value(&sure)).abs() < 1e-12);
    }
}

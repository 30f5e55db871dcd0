//! Visual observation models: how likely a network's output is under each true state, learned by KDE from
//! (score, truth) samples (the paper's "Visual Observations" section).

use serde::{Deserialize, Serialize};

use crate::error::PlanError;
use crate::kde::{trimmed, Kde};

/// The samples file: what the models are fitted on, and where the samples came from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObservationSamples {
    /// Where the samples came from (a network's evaluation run, or a stated synthetic noise model).
    pub source: String,
    pub grounding: GroundingSamples,
    pub relation: RelationSamples,
    /// How often a second description resolves the target (absent: no open question is asked).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub open_question: Option<OpenQuestionSamples>,
}

/// Requests, and how many of them single out the target once a second description of it (the
/// answer to "Which one do you mean?") is folded in.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OpenQuestionSamples {
    pub asked: usize,
    pub resolved: usize,
}

impl OpenQuestionSamples {
    /// P(resolved): the rule of succession, (resolved + 1) / (asked + 2), so that a handful of
    /// samples never makes the open question certain or worthless.
    pub fn rate(&self) -> f64 {
        (self.resolved as f64 + 1.0) / (self.asked as f64 + 2.0)
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GroundingSamples {
    /// Kernel standard deviation (the original used 0.05).
    pub bandwidth: f64,
    /// Extremes dropped from each end of each sorted sample list before fitting (the original used 5).
    pub trim: usize,
    /// Grounding scores of objects that were the referred target.
    pub positive: Vec<f64>,
    /// Grounding scores of objects that were not.
    pub negative: Vec<f64>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RelationSamples {
    /// Kernel standard deviation (the original used 0.2).
    pub bandwidth: f64,
    /// Score entries are raised to at least this and renormalised, in the samples and in every query.
    pub clamp_min: f64,
    /// Score vectors `[parent, child, none]` of pairs whose true relation was parent / child / none.
    pub parent: Vec<[f64; 3]>,
    pub child: Vec<[f64; 3]>,
    pub none: Vec<[f64; 3]>,
}

impl ObservationSamples {
    /// Samples with the original code's kernels: grounding bandwidth 0.05 with the 5 extremes trimmed,
    /// relation bandwidth 0.2 with scores clamped at 0.05.
    pub fn with_original_kernels(
        source: String,
        positive: Vec<f64>,
        negative: Vec<f64>,
        [parent, child, none]: [Vec<[f64; 3]>; 3],
    ) -> Self {
        ObservationSamples {
            source,
            grounding: GroundingSamples {
                bandwidth: 0.05,
                trim: 5,
                positive,
                negative,
            },
            relation: RelationSamples {
                bandwidth: 0.2,
                clamp_min: 0.05,
                parent,
                child,
                none,
            },
            open_question: None,
        }
    }
}

/// Fitted models, ready for likelihood queries.
#[derive(Clone, Debug)]
pub struct ObservationModel {
    ground_pos: Kde,
    ground_neg: Kde,
    relation: [Kde; 3],
    clamp_min: f64,
    open_question: Option<f64>,
}

impl ObservationModel {
    pub fn fit(s: &ObservationSamples) -> Result<Self, PlanError> {
        let g = &s.grounding;
        let ground_pos = Kde::new(
            1,
            g.bandwidth,
            trimmed(g.positive.clone(), g.trim),
            "grounding.positive",
        )?;
        let ground_neg = Kde::new(
            1,
            g.bandwidth,
            trimmed(g.negative.clone(), g.trim),
            "grounding.negative",
        )?;
        if let Some(o) = &s.open_question {
            if o.asked == 0 || o.resolved > o.asked {
                return Err(PlanError::invalid(
                    "open_question",
                    format!(
                        "needs 1 or more asked and resolved <= asked (asked {}, resolved {})",
                        o.asked, o.resolved
                    ),
                ));
            }
        }
        let r = &s.relation;
        if !(0.0..1.0 / 3.0).contains(&r.clamp_min) {
            return Err(PlanError::invalid(
                "relation.clamp_min",
                format!("{} must be in [0, 1/3)", r.clamp_min),
            ));
        }
        // A pair seen as (a, b) with "a under b" is the pair (b, a) with "b on a": each class is fitted on
        // its own samples plus the swapped samples of its mirror class, so the likelihood does not depend
        // on which way round a pair is reported.
        let fit3 = |own: &[[f64; 3]], mirror: &[[f64; 3]], name: &str| {
            let pts = own
                .iter()
                .copied()
                .chain(mirror.iter().map(|x| [x[1], x[0], x[2]]))
                .flat_map(|x| clamp_normalise(x, r.clamp_min))
                .collect();
            Kde::new(3, r.bandwidth, pts, &format!("relation.{name}"))
        };
        Ok(ObservationModel {
            ground_pos,
            ground_neg,
            relation: [
                fit3(&r.parent, &r.child, "parent")?,
                fit3(&r.child, &r.parent, "child")?,
                fit3(&r.none, &r.none, "none")?,
            ],
            clamp_min: r.clamp_min,
            open_question: s.open_question.as_ref().map(OpenQuestionSamples::rate),
        })
    }

    /// P(a second description singles out the target), if measured.
    pub fn open_question_resolves(&self) -> Option<f64> {
        self.open_question
    }

    pub fn from_json(text: &str) -> Result<Self, PlanError> {
        let de = &mut serde_json::Deserializer::from_str(text);
        let s: ObservationSamples = serde_path_to_error::deserialize(de)
            .map_err(|e| PlanError::invalid(e.path().to_string(), e.inner().to_string()))?;
        Self::fit(&s)
    }

    pub fn load(path: &std::path::Path) -> Result<Self, PlanError> {
        let text = std::fs::read_to_string(path).map_err(|e| PlanError::Load {
            path: path.display().to_string(),
            reason: e.to_string(),
        })?;
        Self::from_json(&text).map_err(|e| PlanError::Load {
            path: path.display().to_string(),
            reason: e.to_string(),
        })
    }

    /// `ln p(score | target) - ln p(score | not target)`.
    pub fn grounding_log_ratio(&self, score: f64) -> f64 {
        self.ground_pos.log_density(&[score]) - self.ground_neg.log_density(&[score])
    }

    /// `ln p(scores | class k)` for k in parent, child, none, after the clamp-and-renormalise rule.
    pub fn relation_log_likelihoods(&self, scores: [f64; 3]) -> [f64; 3] {
        let x = clamp_normalise(scores, self.clamp_min);
        [
            self.relation[0].log_density(&x),
            self.relation[1].log_density(&x),
            self.relation[2].log_density(&x),
        ]
    }
}

fn clamp_normalise(x: [f64; 3], min: f64) -> [f64; 3] {
    let c = x.map(|v| v.max(min));
    let s: f64 = c.iter().sum();
    c.map(|v| v / s)
}

/// The stated noise model behind the default samples in `config/observation-model.json`, used until the
/// real networks' evaluation runs replace it. The same model drives the simulator's perception.
pub mod synthetic {
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Beta, Dirichlet, Distribution};

    use super::ObservationSamples;

    /// Parameters of the score noise; see `describe` for the prose.
    #[derive(Clone, Debug, PartialEq)]
    pub struct ScoreNoise {
        /// Target's grounding score ~ Beta(a, b).
        pub target: (f64, f64),
        /// A non-target that matches the expression's words (a same-category distractor) ~ Beta(a, b).
        pub distractor: (f64, f64),
        /// Any other non-target ~ Beta(a, b).
        pub other: (f64, f64),
        /// Fraction of non-targets that are distractors in the fitted samples.
        pub distractor_share: f64,
        /// Dirichlet concentration on the true relation class, and on each other class.
        pub relation_true: f64,
        pub relation_other: f64,
        /// Probability that R-Net confuses the class: the concentration then sits on a wrong class.
        pub relation_confusion: f64,
    }

    impl Default for ScoreNoise {
        fn default() -> Self {
            ScoreNoise {
                target: (5.0, 1.6),
                distractor: (3.0, 2.5),
                other: (1.1, 7.0),
                distractor_share: 0.35,
                relation_true: 6.0,
                relation_other: 1.0,
                relation_confusion: 0.1,
            }
        }
    }

    impl ScoreNoise {
        pub fn describe(&self) -> String {
            format!(
                "synthetic, not measured: generated by `invigorate obs-model generate` from the stated noise model \
                 (tasks/planner/src/obs_model.rs, synthetic::ScoreNoise): grounding score of the target ~ Beta{:?}, \
                 of a same-category distractor ~ Beta{:?}, of any other object ~ Beta{:?}, distractors are {} of \
                 non-targets; relation score vector ~ Dirichlet with concentration {} on the true class and {} on \
                 the others, moved to a uniformly chosen wrong class with probability {}. Replace with the networks' \
                 measured (score, truth) pairs when they exist.",
                self.target,
                self.distractor,
                self.other,
                self.distractor_share,
                self.relation_true,
                self.relation_other,
                self.relation_confusion
            )
        }

        pub fn grounding_score(
            &self,
            rng: &mut impl Rng,
            is_target: bool,
            is_distractor: bool,
        ) -> f64 {
            let (a, b) = if is_target {
                self.target
            } else if is_distractor {
                self.distractor
            } else {
                self.other
            };
            Beta::new(a, b).expect("valid beta").sample(rng)
        }

        pub fn relation_scores(&self, rng: &mut impl Rng, truth: usize) -> [f64; 3] {
            let peak = if rng.gen::<f64>() < self.relation_confusion {
                (truth + rng.gen_range(1..3)) % 3
            } else {
                truth
            };
            let mut alpha = [self.relation_other; 3];
            alpha[peak] = self.relation_true;
            let v = Dirichlet::new(&alpha).expect("valid dirichlet").sample(rng);
            [v[0], v[1], v[2]]
        }

        /// `n` samples per grounding truth and per relation class.
        pub fn samples(&self, seed: u64, n: usize) -> ObservationSamples {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let positive = (0..n)
                .map(|_| self.grounding_score(&mut rng, true, false))
                .collect();
            let negative = (0..n)
                .map(|_| {
                    let d = rng.gen::<f64>() < self.distractor_share;
                    self.grounding_score(&mut rng, false, d)
                })
                .collect();
            let mut rel = |k| (0..n).map(|_| self.relation_scores(&mut rng, k)).collect();
            let rel = [rel(0), rel(1), rel(2)];
            ObservationSamples::with_original_kernels(self.describe(), positive, negative, rel)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model() -> ObservationModel {
        ObservationModel::fit(&synthetic::ScoreNoise::default().samples(1, 300)).unwrap()
    }

    #[test]
    fn high_scores_favour_the_target() {
        let m = model();
        assert!(m.grounding_log_ratio(0.9) > 1.0);
        assert!(m.grounding_log_ratio(0.05) < -1.0);
    }

    #[test]
    fn relation_likelihood_peaks_at_its_class() {
        let m = model();
        for k in 0..3 {
            let mut v = [0.1; 3];
            v[k] = 0.8;
            let l = m.relation_log_likelihoods(v);
            let best = (0..3).max_by(|&a, &b| l[a].total_cmp(&l[b])).unwrap();
            assert_eq!(best, k, "{l:?}");
        }
    }

    #[test]
    fn malformed_file_names_the_field() {
        let e = ObservationModel::from_json(
            r#"{"source":"x","grounding":{"bandwidth":0.05,"trim":0,"positive":[0.5],"negative":[0.1]},
               "relation":{"bandwidth":0.2,"clamp_min":0.05,"parent":[[0.1,0.2]],"child":[],"none":[]}}"#,
        )
        .unwrap_err();
        assert!(e.to_string().contains("relation.parent[0]"), "{e}");
    }

    #[test]
    fn the_open_question_rate_is_the_rule_of_succession_and_bad_counts_are_refused() {
        let mut s = synthetic::ScoreNoise::default().samples(1, 300);
        assert_eq!(
            ObservationModel::fit(&s).unwrap().open_question_resolves(),
            None
        );
        s.open_question = Some(OpenQuestionSamples {
            asked: 18,
            resolved: 5,
        });
        // (5 + 1) / (18 + 2)
        let r = ObservationModel::fit(&s).unwrap().open_question_resolves();
        assert!((r.unwrap() - 0.3).abs() < 1e-12, "{r:?}");
        // It reads back from the samples file as written.
        let back = ObservationModel::from_json(&serde_json::to_string(&s).unwrap()).unwrap();
        assert_eq!(back.open_question_resolves(), r);
        for (asked, resolved) in [(0, 0), (3, 4)] {
            s.open_question = Some(OpenQuestionSamples { asked, resolved });
            let e = ObservationModel::fit(&s).unwrap_err().to_string();
            assert!(e.contains("open_question"), "{e}");
        }
    }
}

//! The factored, object-centric belief: per-object target beliefs b(s_i), per-pair blocking beliefs
//! b(s_ij) over {parent, child, none}, and the virtual "hidden target" node derived from them.

use std::collections::{BTreeMap, BTreeSet};

use invigorate_msg::{
    Answer, Interpretation, ObjectId, Percept, Response, Stacking, StatedRelation,
};
use serde::{Deserialize, Serialize};

use crate::config::PlannerConfig;
use crate::error::{check_distribution, check_range, PlanError};
use crate::obs_model::ObservationModel;

/// Objects a belief can hold: with the hidden node they fit the 64-bit masks of the grasp macros.
pub const MAX_OBJECTS: usize = 63;

/// What the belief keeps between steps; the ablations of the paper switch parts of it off.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Memory {
    /// Visual observations and answers accumulate.
    Full,
    /// Only the latest visual observation, all answers ("w/o visual history").
    AnswersOnly,
    /// Only the latest visual observation and the latest answer ("w/o history").
    Latest,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectBelief {
    pub id: ObjectId,
    /// P(target) from the visual observations alone.
    pub visual: f64,
    /// Likelihood of all answers so far given `[this object is a target, it is not]`, scaled so the larger is 1.
    #[serde(default = "no_answers")]
    pub answers: [f64; 2],
    /// The latest raw grounding score (the greedy baseline acts on it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub last_score: Option<f64>,
}

fn no_answers() -> [f64; 2] {
    [1.0, 1.0]
}

impl ObjectBelief {
    /// b(s_i = 1): the visual belief combined with the answers.
    pub fn target(&self) -> f64 {
        let yes = self.visual * self.answers[0];
        let no = (1.0 - self.visual) * self.answers[1];
        if yes == 0.0 {
            0.0
        } else {
            yes / (yes + no)
        }
    }
}

/// Blocking belief of an unordered pair, stored with `a < b`: `p = [a under b, a on b, none]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PairBelief {
    pub a: ObjectId,
    pub b: ObjectId,
    pub p: [f64; 3],
    /// The latest raw R-Net score vector, oriented like `p`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub last_scores: Option<[f64; 3]>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AnswerRecord {
    pub object: ObjectId,
    pub pointing: bool,
    pub response: Response,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Belief {
    /// Sorted by id.
    #[serde(default)]
    pub objects: Vec<ObjectBelief>,
    /// Sorted by (a, b), one entry per pair of present objects.
    #[serde(default)]
    pub relations: Vec<PairBelief>,
    /// The object a pointed "yes" confirmed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub confirmed: Option<ObjectId>,
    /// Answers that shaped `answers` (for contradiction reports and replay).
    #[serde(default)]
    pub history: Vec<AnswerRecord>,
    /// Extra descriptions given after yes/no, to be merged into the expression and re-grounded.
    #[serde(default)]
    pub expressions: Vec<String>,
    /// What the request says lies on what, as the latest percept grounded it (not accumulated: the
    /// words are said once and re-grounded with every frame).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stated: Option<StatedRelation>,
    /// P(the object the words name as the context was grasped already): each frame grounds the
    /// context phrase over the objects still there, so once the knife of "the box under the knife"
    /// is taken away, the phrase lands on whatever resembles it most; this share of the words is
    /// spent. Only the robot's grasps spend it (`remove`): an object that merely drops out of a
    /// frame may be back in the next. A different statement (another phrase or relation than
    /// `spent_on`) starts unspent.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub stated_spent: f64,
    /// The statement (relation, phrase) `stated_spent` was spent on.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub spent_on: Option<(Stacking, String)>,
}

fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

fn uniform() -> [f64; 3] {
    [1.0 / 3.0; 3]
}

fn swap(p: [f64; 3]) -> [f64; 3] {
    [p[1], p[0], p[2]]
}

fn logistic(logit: f64) -> f64 {
    1.0 / (1.0 + (-logit).exp())
}

impl Belief {
    pub fn ids(&self) -> Vec<ObjectId> {
        self.objects.iter().map(|o| o.id).collect()
    }

    pub fn index_of(&self, id: ObjectId) -> Option<usize> {
        self.objects.binary_search_by_key(&id, |o| o.id).ok()
    }

    pub fn object(&self, id: ObjectId) -> Option<&ObjectBelief> {
        self.index_of(id).map(|i| &self.objects[i])
    }

    /// b(s_ij) oriented as asked: `[a under b, a on b, none]`.
    pub fn relation(&self, a: ObjectId, b: ObjectId) -> Option<[f64; 3]> {
        let (lo, hi) = if a < b { (a, b) } else { (b, a) };
        let r = self
            .relations
            .binary_search_by_key(&(lo, hi), |r| (r.a, r.b))
            .ok()
            .map(|i| self.relations[i].p)?;
        Some(if a < b { r } else { swap(r) })
    }

    /// Every pair's blocking belief, in `relations`' order, given that `objects[target]` is the
    /// target, with what the person said folded in; None where they said nothing of what lies on
    /// what. The context phrase names object j with `stated.context`'s probability, and for that
    /// pair the stated relation holds: Jeffrey's rule, `p' = (1 - w) p + w e`, for w = P(context =
    /// j) times the share of the words not yet spent (`stated_spent`). The share the phrase puts on
    /// the target itself is not handed to the others: renormalised, a phrase grounded 98% on the
    /// target would make the object with the next 2% surely lie on it. Pairs without the target
    /// keep the camera's belief.
    pub fn relations_given_target(&self, target: usize) -> Option<Vec<[f64; 3]>> {
        let stated = self.stated.as_ref()?;
        let t = self.objects.get(target)?.id;
        let share = |id| share_of(stated, id);
        // P(the context object is still on the table).
        let left = 1.0 - self.stated_spent;
        if share(t) >= 1.0 - 1e-9 || left <= 1e-9 {
            return None;
        }
        Some(
            self.relations
                .iter()
                .map(|r| {
                    let (other, target_is_a) = match (r.a == t, r.b == t) {
                        (true, _) => (r.b, true),
                        (_, true) => (r.a, false),
                        _ => return r.p,
                    };
                    let w = (left * share(other)).clamp(0.0, 1.0);
                    // `p = [a under b, a on b, none]`: the target under the context is index 0
                    // where the target is a.
                    let under = match stated.stacking {
                        Stacking::ContextOnTarget => target_is_a,
                        Stacking::TargetOnContext => !target_is_a,
                    };
                    let k = if under { 0 } else { 1 };
                    let mut p = r.p.map(|v| (1.0 - w) * v);
                    p[k] += w;
                    p
                })
                .collect(),
        )
    }

    /// P(object i lies on the hidden target) for every object, given that the target is hidden,
    /// with what the person said folded in: "the remote under the book" with the remote nowhere
    /// seen puts it under the book, so the book lies on it with the phrase's share of the book
    /// (Jeffrey's rule on `prior_on`, as `relations_given_target`). None where nothing was said of
    /// what lies on the target ("the remote on the book" says nothing of what hides it).
    pub fn hidden_on_given_words(&self, prior_on: f64) -> Option<Vec<f64>> {
        let stated = self.stated.as_ref()?;
        let left = 1.0 - self.stated_spent;
        if stated.stacking != Stacking::ContextOnTarget || left <= 1e-9 {
            return None;
        }
        Some(
            self.objects
                .iter()
                .map(|o| {
                    let w = (left * share_of(stated, o.id)).clamp(0.0, 1.0);
                    (1.0 - w) * prior_on + w
                })
                .collect(),
        )
    }

    /// What the blocking graphs for `goal` (an object's index, or `objects.len()` for the hidden
    /// target) are drawn from with the words folded in: each pair's relation and each object's
    /// P(lying on the hidden target), the camera's where the words say nothing of them; None where
    /// they say nothing for that goal.
    pub fn given_words(&self, goal: usize, prior_on: f64) -> Option<(Vec<[f64; 3]>, Vec<f64>)> {
        let n = self.objects.len();
        if goal < n {
            Some((self.relations_given_target(goal)?, vec![prior_on; n]))
        } else {
            let camera = self.relations.iter().map(|r| r.p).collect();
            Some((camera, self.hidden_on_given_words(prior_on)?))
        }
    }

    /// Checks a belief that came from outside (a file, the wire): every probability finite and in range,
    /// ids sorted and unique, one relation per pair of present objects.
    pub fn validate(&self) -> Result<(), PlanError> {
        if self.objects.len() > MAX_OBJECTS {
            return Err(PlanError::TooManyObjects {
                n: self.objects.len(),
                max: MAX_OBJECTS,
            });
        }
        let mut seen = BTreeSet::new();
        for (k, o) in self.objects.iter().enumerate() {
            if !seen.insert(o.id) {
                return Err(PlanError::Duplicate {
                    field: "belief.objects".into(),
                    id: o.id,
                });
            }
            check_range(&format!("belief.objects[{k}].visual"), o.visual, 0.0, 1.0)?;
            for j in 0..2 {
                check_range(
                    &format!("belief.objects[{k}].answers[{j}]"),
                    o.answers[j],
                    0.0,
                    1.0,
                )?;
            }
            if o.answers == [0.0, 0.0] {
                return Err(PlanError::invalid(
                    format!("belief.objects[{k}].answers"),
                    "both likelihoods are 0: the answers contradict each other",
                ));
            }
            if let Some(s) = o.last_score {
                check_range(&format!("belief.objects[{k}].last_score"), s, 0.0, 1.0)?;
            }
        }
        if self.objects.windows(2).any(|w| w[0].id > w[1].id) {
            return Err(PlanError::invalid("belief.objects", "must be sorted by id"));
        }
        let mut pairs = BTreeSet::new();
        for (k, r) in self.relations.iter().enumerate() {
            let field = format!("belief.relations[{k}]");
            for id in [r.a, r.b] {
                if !seen.contains(&id) {
                    return Err(PlanError::UnknownObject {
                        field: field.clone(),
                        id,
                    });
                }
            }
            if r.a >= r.b {
                return Err(PlanError::invalid(&field, "needs a < b"));
            }
            if !pairs.insert((r.a, r.b)) {
                return Err(PlanError::invalid(&field, "pair appears more than once"));
            }
            check_distribution(&format!("{field}.p"), &r.p)?;
        }
        let n = self.objects.len();
        if pairs.len() != n * n.saturating_sub(1) / 2 {
            return Err(PlanError::invalid(
                "belief.relations",
                format!(
                    "needs one entry per pair of objects ({}), has {}",
                    n * n.saturating_sub(1) / 2,
                    pairs.len()
                ),
            ));
        }
        if let Some(c) = self.confirmed {
            if !seen.contains(&c) {
                return Err(PlanError::UnknownObject {
                    field: "belief.confirmed".into(),
                    id: c,
                });
            }
        }
        if let Some(s) = &self.stated {
            validate_shares("belief.stated.context", &s.context, |id| seen.contains(&id))?;
        }
        check_range("belief.stated_spent", self.stated_spent, 0.0, 1.0)?;
        Ok(())
    }

    /// Bayes update with one complete percept. Objects missing from it are gone (they keep no mass), new
    /// ones get the configured priors. The belief is unchanged when the percept is rejected.
    pub fn observe(
        &mut self,
        cfg: &PlannerConfig,
        model: &ObservationModel,
        percept: &Percept,
        memory: Memory,
    ) -> Result<(), PlanError> {
        let present = validate_percept(percept)?;
        let mut objects = Vec::with_capacity(present.len());
        for &id in &present {
            let o = match self.object(id) {
                Some(o) if memory == Memory::Full => o.clone(),
                Some(o) => ObjectBelief {
                    visual: cfg.new_object_prior,
                    ..o.clone()
                },
                None => ObjectBelief {
                    id,
                    visual: cfg.new_object_prior,
                    // Once a target is confirmed nothing new can be it.
                    answers: if self.confirmed.is_some() {
                        [0.0, 1.0]
                    } else {
                        [1.0, 1.0]
                    },
                    last_score: None,
                },
            };
            objects.push(o);
        }
        for g in &percept.grounding {
            let o = &mut objects[present.binary_search(&g.object).expect("validated")];
            let filtered = g
                .subject_class_score
                .is_some_and(|c| c < cfg.class_filter_threshold);
            let p = if filtered {
                0.0
            } else {
                let prior = o.visual.clamp(1e-12, 1.0 - 1e-12);
                logistic((prior / (1.0 - prior)).ln() + model.grounding_log_ratio(g.score))
            };
            o.visual = p.clamp(cfg.clip_min, 1.0 - cfg.clip_min);
            o.last_score = Some(g.score);
        }

        let mut relations = BTreeMap::new();
        for (i, &a) in present.iter().enumerate() {
            for &b in &present[i + 1..] {
                let old = self
                    .relation(a, b)
                    .filter(|_| memory == Memory::Full)
                    .unwrap_or_else(uniform);
                relations.insert((a, b), (old, None));
            }
        }
        for r in &percept.relations {
            let (key, scores) = if r.a < r.b {
                ((r.a, r.b), r.scores)
            } else {
                ((r.b, r.a), swap(r.scores))
            };
            let entry = relations.get_mut(&key).expect("validated");
            let l = model.relation_log_likelihoods(scores);
            let max = l.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
            let mut post = [0.0; 3];
            for k in 0..3 {
                post[k] = entry.0[k] * (l[k] - max).exp();
            }
            let s: f64 = post.iter().sum();
            if s > 0.0 {
                entry.0 = post.map(|v| v / s);
            }
            entry.1 = Some(scores);
        }
        self.objects = objects;
        self.relations = relations
            .into_iter()
            .map(|((a, b), (p, last_scores))| PairBelief {
                a,
                b,
                p,
                last_scores,
            })
            .collect();
        if let Some(c) = self.confirmed {
            if self.index_of(c).is_none() {
                self.confirmed = None;
            }
        }
        if let (Some((stacking, phrase)), Some(new)) = (&self.spent_on, &percept.stated) {
            if (*stacking, phrase) != (new.stacking, &new.phrase) {
                self.stated_spent = 0.0;
                self.spent_on = None;
            }
        }
        self.stated = percept.stated.clone();
        Ok(())
    }

    /// Applies the textual observation model. Returns the extra description, if any, for re-grounding.
    /// An answer that contradicts the earlier ones is rejected and the belief stays as it was.
    pub fn answer(
        &mut self,
        cfg: &PlannerConfig,
        answer: &Answer,
        memory: Memory,
    ) -> Result<Option<String>, PlanError> {
        let q = &answer.question;
        if self.index_of(q.object).is_none() {
            return Err(PlanError::UnknownObject {
                field: "answer.question.object".into(),
                id: q.object,
            });
        }
        let interp = interpretation_vector(self, q)?;
        let mut next = self.clone();
        if memory == Memory::Latest {
            for o in &mut next.objects {
                o.answers = [1.0, 1.0];
            }
            next.confirmed = None;
            next.history.clear();
        }
        let eps = cfg.epsilon;
        for (o, &m) in next.objects.iter_mut().zip(&interp) {
            // The paper's table for a pointed question (m one-hot), generalised to a caption the person
            // resolves to object j with probability m_j.
            let (l_target, l_not) = match answer.response {
                Response::Yes => (m, eps * (1.0 - m)),
                Response::No => (1.0 - m, 1.0 - eps * (1.0 - m)),
            };
            o.answers[0] *= l_target;
            o.answers[1] *= l_not;
            let scale = o.answers[0].max(o.answers[1]);
            if scale > 0.0 {
                o.answers = o.answers.map(|v| v / scale);
            }
        }
        let contradiction = || PlanError::Contradiction {
            object: q.object,
            response: format!("{:?}", answer.response).to_lowercase(),
            earlier: if next.history.is_empty() {
                "none".into()
            } else {
                next.history
                    .iter()
                    .map(|h| format!("{:?} to {}", h.response, h.object).to_lowercase())
                    .collect::<Vec<_>>()
                    .join(", ")
            },
        };
        if next.objects.iter().any(|o| o.answers == [0.0, 0.0]) {
            return Err(contradiction());
        }
        if answer.response == Response::Yes {
            if next.objects.iter().all(|o| o.target() == 0.0) {
                return Err(contradiction());
            }
            if q.pointing || interp.iter().filter(|&&m| m > 0.0).count() == 1 {
                let sure = interp
                    .iter()
                    .position(|&m| m == 1.0)
                    .map(|i| next.objects[i].id);
                next.confirmed = sure.or(next.confirmed);
            }
        }
        next.history.push(AnswerRecord {
            object: q.object,
            pointing: q.pointing,
            response: answer.response,
        });
        let extra = answer
            .extra
            .as_ref()
            .map(|s| s.trim().to_string())
            .filter(|s| !s.is_empty());
        if let Some(e) = &extra {
            next.expressions.push(e.clone());
        }
        *self = next;
        Ok(extra)
    }

    /// Drops a grasped object and its relations.
    pub fn remove(&mut self, id: ObjectId) {
        self.objects.retain(|o| o.id != id);
        self.relations.retain(|r| r.a != id && r.b != id);
        if self.confirmed == Some(id) {
            self.confirmed = None;
        }
        if let Some(s) = &mut self.stated {
            if let Some(c) = s.context.iter().find(|c| c.object == id) {
                self.stated_spent += (1.0 - self.stated_spent) * c.p;
                self.spent_on = Some((s.stacking, s.phrase.clone()));
            }
            s.context.retain(|c| c.object != id);
        }
    }
}

/// The share of the context phrase's grounding on object `id`.
fn share_of(stated: &StatedRelation, id: ObjectId) -> f64 {
    stated
        .context
        .iter()
        .find(|c| c.object == id)
        .map_or(0.0, |c| c.p)
}

/// A distribution over objects (a listener's, a phrase's grounding): each object known and listed
/// once, each share in [0, 1], their sum at most 1.
fn validate_shares(
    field: &str,
    shares: &[Interpretation],
    known: impl Fn(ObjectId) -> bool,
) -> Result<(), PlanError> {
    let mut seen = BTreeSet::new();
    for (k, c) in shares.iter().enumerate() {
        let f = format!("{field}[{k}]");
        if !known(c.object) {
            return Err(PlanError::UnknownObject {
                field: format!("{f}.object"),
                id: c.object,
            });
        }
        if !seen.insert(c.object) {
            return Err(PlanError::Duplicate {
                field: format!("{f}.object"),
                id: c.object,
            });
        }
        check_range(&format!("{f}.p"), c.p, 0.0, 1.0)?;
    }
    let sum: f64 = shares.iter().map(|c| c.p).sum();
    if sum > 1.0 + 1e-6 {
        return Err(PlanError::invalid(
            field.to_string(),
            format!("probabilities sum to {sum} > 1"),
        ));
    }
    Ok(())
}

/// m_j: the probability the person takes the question to be about object j (one-hot when pointing).
pub fn interpretation_vector(
    belief: &Belief,
    q: &invigorate_msg::Question,
) -> Result<Vec<f64>, PlanError> {
    let mut m = vec![0.0; belief.objects.len()];
    match (&q.interpretation, q.pointing) {
        (Some(list), false) => {
            validate_shares("question.interpretation", list, |id| {
                belief.index_of(id).is_some()
            })?;
            for e in list {
                m[belief.index_of(e.object).expect("checked")] += e.p;
            }
        }
        _ => m[belief.index_of(q.object).expect("checked by caller")] = 1.0,
    }
    Ok(m)
}

/// Returns the sorted present ids after checking every field of the percept.
fn validate_percept(p: &Percept) -> Result<Vec<ObjectId>, PlanError> {
    if p.objects.len() > MAX_OBJECTS {
        return Err(PlanError::TooManyObjects {
            n: p.objects.len(),
            max: MAX_OBJECTS,
        });
    }
    let mut ids = p.objects.clone();
    ids.sort_unstable();
    if let Some(w) = ids.windows(2).find(|w| w[0] == w[1]) {
        return Err(PlanError::Duplicate {
            field: "percept.objects".into(),
            id: w[0],
        });
    }
    let known = |field: String, id| {
        if ids.binary_search(&id).is_ok() {
            Ok(())
        } else {
            Err(PlanError::UnknownObject { field, id })
        }
    };
    let mut grounded = BTreeSet::new();
    for (k, g) in p.grounding.iter().enumerate() {
        let field = format!("percept.grounding[{k}]");
        known(format!("{field}.object"), g.object)?;
        if !grounded.insert(g.object) {
            return Err(PlanError::Duplicate {
                field: format!("{field}.object"),
                id: g.object,
            });
        }
        check_range(&format!("{field}.score"), g.score, 0.0, 1.0)?;
        if let Some(c) = g.subject_class_score {
            check_range(&format!("{field}.subject_class_score"), c, 0.0, 1.0)?;
        }
    }
    let mut related = BTreeSet::new();
    for (k, r) in p.relations.iter().enumerate() {
        let field = format!("percept.relations[{k}]");
        known(format!("{field}.a"), r.a)?;
        known(format!("{field}.b"), r.b)?;
        if r.a == r.b {
            return Err(PlanError::invalid(
                &field,
                "a relation needs two different objects",
            ));
        }
        if !related.insert((r.a.min(r.b), r.a.max(r.b))) {
            return Err(PlanError::invalid(&field, "pair appears more than once"));
        }
        for (j, v) in r.scores.iter().enumerate() {
            check_range(&format!("{field}.scores[{j}]"), *v, 0.0, 1.0)?;
        }
        if r.scores.iter().sum::<f64>() <= 0.0 {
            return Err(PlanError::invalid(format!("{field}.scores"), "all zero"));
        }
    }
    if let Some(s) = &p.stated {
        validate_shares("percept.stated.context", &s.context, |id| {
            ids.binary_search(&id).is_ok()
        })?;
    }
    Ok(ids)
}

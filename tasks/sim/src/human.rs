//! The simulated person: picks a target, describes it, and answers questions truthfully.

use invigorate_msg::{Answer, Question, Response};
use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::camera::Render;
use crate::config::{HumanConfig, PerceptionNoise};
use crate::language::{choose_expression, extra_description, Utterance};
use crate::scene::Scene;

/// The paper's two test splits.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum Split {
    /// The target is chosen before the clutter is seen: uniformly.
    A,
    /// The target is chosen to be hard: occluded, blocked, undetectable or ambiguous.
    B,
}

impl Split {
    pub fn label(self) -> &'static str {
        match self {
            Split::A => "Test A",
            Split::B => "Test B",
        }
    }
}

/// How hard each object is as a target: one point each for occluded (> 50%), blocked (something rests
/// on it), undetectable (less visible than the detector's floor), ambiguous (same category twice).
pub fn hardness(scene: &Scene, render: &Render, noise: &PerceptionNoise) -> Vec<u32> {
    scene
        .objects
        .iter()
        .enumerate()
        .map(|(k, o)| {
            let occ = render.occlusion(k);
            let same = scene
                .objects
                .iter()
                .filter(|p| p.category == o.category)
                .count();
            (occ > 0.5) as u32
                + !scene.resting_on(o.id).is_empty() as u32
                + (1.0 - occ < noise.min_visible) as u32
                + (same >= 2) as u32
        })
        .collect()
}

pub fn choose_target(
    rng: &mut impl Rng,
    scene: &Scene,
    render: &Render,
    noise: &PerceptionNoise,
    split: Split,
) -> u32 {
    match split {
        Split::A => scene.objects[rng.gen_range(0..scene.objects.len())].id,
        Split::B => {
            let h = hardness(scene, render, noise);
            let max = *h.iter().max().expect("non-empty scene");
            let hardest: Vec<u32> = scene
                .objects
                .iter()
                .zip(&h)
                .filter(|(_, &v)| v == max)
                .map(|(o, _)| o.id)
                .collect();
            hardest[rng.gen_range(0..hardest.len())]
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Human {
    pub target: u32,
    pub utterance: Utterance,
    pub cfg: HumanConfig,
}

impl Human {
    pub fn new(rng: &mut impl Rng, scene: &Scene, target: u32, cfg: &HumanConfig) -> Human {
        let mut weights = cfg.kind_weights;
        if scene.objects.iter().any(|o| o.rests_on.contains(&target)) {
            weights[4] *= cfg.covered_relational_boost;
        }
        let expr = choose_expression(rng, scene, target, &weights);
        Human {
            target,
            utterance: Utterance::new(expr),
            cfg: cfg.clone(),
        }
    }

    /// Which object the person takes a question to be about: the pointed one, or for a caption without
    /// pointing one of the objects the caption fits, at random (None if it fits nothing).
    pub fn referent(
        &self,
        rng: &mut impl Rng,
        scene: &Scene,
        question: &Question,
        caption: Option<&Utterance>,
    ) -> Option<u32> {
        if question.pointing {
            return scene.get(question.object).map(|o| o.id);
        }
        let fits = caption.map(|c| c.fits(scene)).unwrap_or_default();
        (!fits.is_empty()).then(|| fits[rng.gen_range(0..fits.len())])
    }

    /// A truthful answer about the referent; after a "no", sometimes an extra description of where the
    /// target is relative to the referent, which also sharpens the person's own utterance.
    pub fn answer(
        &mut self,
        rng: &mut impl Rng,
        scene: &Scene,
        question: &Question,
        caption: Option<&Utterance>,
    ) -> (Answer, Option<u32>) {
        let referent = self.referent(rng, scene, question, caption);
        let yes = referent == Some(self.target);
        let mut extra = None;
        if !yes && rng.gen::<f64>() < self.cfg.extra_description_rate {
            if let Some((side, pivot, text)) =
                referent.and_then(|r| extra_description(scene, self.target, r))
            {
                self.utterance.refinements.push((side, pivot));
                extra = Some(text);
            }
        }
        (
            Answer {
                question: question.clone(),
                response: if yes { Response::Yes } else { Response::No },
                extra,
            },
            referent,
        )
    }
}

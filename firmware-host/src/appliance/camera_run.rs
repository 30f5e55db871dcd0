//! One episode on the camera backend (NanoDet on the robot's head camera), as `invigorate run` sets
//! it up: the built-in planner with the observation model measured on the real scenes.

use std::path::PathBuf;
use std::sync::Arc;

use anyhow::Context;
use invigorate_planner::Policy;

use super::{Backend, EpisodeReport, EpisodeSetup};
use crate::defaults;

/// One episode on the camera backend, as `run` sets it up.
pub struct CameraRun {
    pub config: crate::appliance::ApplianceConfig,
    /// The booted O-Net.
    pub detector: Arc<invigorate_vision::nanodet::Detector>,
    /// The booted G-Net with its objectness; None: the lexical stand-in grounds.
    pub grounding: Option<Arc<invigorate_gnet::Grounding>>,
    pub say: String,
    pub policy: Policy,
    pub seed: u64,
    pub log: PathBuf,
    pub print: bool,
    pub shutdown: tokio::sync::watch::Receiver<bool>,
    pub networks: Vec<crate::boot::NetworkReady>,
    /// Where each planning step's task times go (`invigorate latency`).
    pub probe: Option<tokio::sync::mpsc::UnboundedSender<super::StepTiming>>,
    /// See `EpisodeSetup::monitor_linger`.
    pub monitor_linger: std::time::Duration,
    /// Observation-model samples (the JSON of config/observation-model-camera.json) instead of the
    /// built-in ones (`bench --photos` leaves the episode's photo out of them).
    pub observation_model_json: Option<String>,
    /// The live view (Foxglove WebSocket) the episode's log also goes to.
    pub live: Option<Arc<super::live::LiveView>>,
    /// An annotated picture per decision goes here (`step-NN.png`: the camera image with the
    /// candidates, their track ids and captions, the target belief, the question or grasp).
    pub png_dir: Option<PathBuf>,
    /// See `EpisodeSetup::progress`.
    pub progress: Option<crate::runtime::Progress>,
    /// Faults injected into the episode's tasks (tests).
    pub panics: super::InjectedPanics,
}

impl CameraRun {
    /// INVIGORATE, seed 0, quiet, never shut down from outside.
    pub fn new(
        config: crate::appliance::ApplianceConfig,
        detector: Arc<invigorate_vision::nanodet::Detector>,
        say: &str,
        log: PathBuf,
    ) -> Self {
        CameraRun {
            config,
            detector,
            grounding: None,
            say: say.to_string(),
            policy: Policy::Full,
            seed: 0,
            log,
            print: false,
            shutdown: tokio::sync::watch::channel(false).1,
            networks: vec![],
            probe: None,
            monitor_linger: std::time::Duration::ZERO,
            observation_model_json: None,
            png_dir: None,
            live: None,
            progress: None,
            panics: Default::default(),
        }
    }

    pub async fn run(self, session: zenoh::Session) -> anyhow::Result<EpisodeReport> {
        let mut world = defaults::camera_world()?;
        let given = self
            .observation_model_json
            .as_deref()
            .unwrap_or(defaults::OBSERVATION_MODEL_CAMERA_JSON);
        let mut samples: invigorate_planner::ObservationSamples =
            serde_json::from_str(given).context("the camera observation model")?;
        if self.grounding.is_none() {
            // The open question's rate was measured for G-Net's re-grounding of a description;
            // the lexical stand-in has none measured, so it is not offered the open question.
            samples.open_question = None;
        }
        samples.relation = relation_samples(self.grounding.as_deref(), samples.relation)?;
        world.model = invigorate_planner::ObservationModel::fit(&samples)?;
        let model_json = serde_json::to_string(&samples)?;
        let setup = EpisodeSetup {
            seed: self.seed,
            policy: self.policy,
            log: self.log,
            planner: world.planner,
            model: world.model,
            motion: Arc::new(invigorate_motion::default_planner()),
            config: self.config,
            observation_model_json: model_json,
            panics: self.panics,
            print: self.print,
            png_dir: self.png_dir,
            pictures: false,
            shutdown: self.shutdown,
            networks: self.networks,
            backend: Backend::Camera {
                detector: self.detector,
                grounding: self.grounding,
            },
            clock: crate::runtime::Clock::wall(),
            probe: self.probe,
            monitor_linger: self.monitor_linger,
            log_fails_after: None,
            live: self.live.clone(),
            progress: self.progress.clone(),
        };
        crate::appliance::run_episode(session, setup, &self.say).await
    }
}

/// The relation samples an episode plans with, by the relation source booted: R-Net's depth half its
/// own (measured on held-out simulated tables: it reads every frame whose cloud has depth); R-Net's
/// image half those of the camera model (`given`, measured on the photos by `relate eval`); the
/// stacking rule that stands in otherwise the built-in simulated model's.
pub fn relation_samples(
    g: Option<&invigorate_gnet::Grounding>,
    given: invigorate_planner::RelationSamples,
) -> anyhow::Result<invigorate_planner::RelationSamples> {
    match g {
        Some(g) if g.depth.is_some() => defaults::depth_relation_samples(),
        Some(g) if g.rnet.is_some() => Ok(given),
        _ => {
            let built_in: invigorate_planner::ObservationSamples =
                serde_json::from_str(defaults::OBSERVATION_MODEL_JSON)
                    .context("built-in config/observation-model.json")?;
            Ok(built_in.relation)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_relation_source_plans_with_the_samples_measured_for_it() {
        let w = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../weights");
        let grounding = || {
            crate::boot::with_encoder_if_needed(invigorate_gnet::Grounding::new(
                invigorate_gnet::GNet::load(&w.join("gnet.safetensors")).unwrap(),
                invigorate_gnet::WordVectors::load(&w.join("glove-6b-50d-top.safetensors"))
                    .unwrap(),
            ))
            .unwrap()
        };
        let camera: invigorate_planner::ObservationSamples =
            serde_json::from_str(defaults::OBSERVATION_MODEL_CAMERA_JSON).unwrap();
        let built_in: invigorate_planner::ObservationSamples =
            serde_json::from_str(defaults::OBSERVATION_MODEL_JSON).unwrap();
        let depth = defaults::depth_relation_samples().unwrap();
        // The three sources' samples differ, so the choice below is seen.
        assert_ne!(camera.relation.parent, built_in.relation.parent);
        assert_ne!(depth.parent, camera.relation.parent);
        let pick = |g: Option<&invigorate_gnet::Grounding>| {
            relation_samples(g, camera.relation.clone()).unwrap().parent
        };
        // The stacking rule (no G-Net, or G-Net alone): the built-in simulated samples.
        assert_eq!(pick(None), built_in.relation.parent);
        assert_eq!(pick(Some(&grounding())), built_in.relation.parent);
        // R-Net's depth half: its own, measured on held-out simulated tables.
        let d = invigorate_gnet::depth_relations::DepthRelations::load(
            &w.join("rnet-depth.safetensors"),
        )
        .unwrap();
        assert_eq!(
            pick(Some(&grounding().with_depth_relations(d))),
            depth.parent
        );
        assert!(depth.parent.len() >= 100 && depth.none.len() >= 100);
    }
}

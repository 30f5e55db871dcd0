//! `invigorate plan`: one planning step from a JSON file, for scripting and inspection.

use std::collections::BTreeMap;
use std::io::Read;
use std::path::PathBuf;

use anyhow::Context;
use invigorate_msg::{Answer, Interpretation, ObjectId, Percept};
use invigorate_planner::{Belief, Decision, PlanningState, Policy};
use serde::{Deserialize, Serialize};

use invigorate::defaults;

pub const FORMAT_HELP: &str = r#"The input is one JSON object; every field but "policy" is optional:
  {
    "policy": "full",              full | no_interaction | no_pointing | no_history |
                                   no_visual_history | no_tree_search | greedy
    "seed": 7,                     the episode's seed: decision k samples its blocking graphs with
                                   the seed the robot and the benchmark use (same input, same output)
    "decisions": 0,                decisions already made this episode (k)
    "questions_asked": 0,          questions asked before this input's answer
    "belief": { ... },             the belief to start from (the "belief" of an earlier output);
                                   absent: nothing seen yet
    "percept": {                   a new observation, applied first
      "objects": [1, 2],           every tracked object present now
      "grounding": [{"object": 1, "score": 0.9}, {"object": 2, "score": 0.4}],
      "relations": [{"a": 1, "b": 2, "scores": [0.8, 0.1, 0.1]}]
                                   [a under b, a on b, no relation]
    },
    "answer": {                    the person's reply to the last question, applied second
      "question": {"object": 2, "pointing": true},
      "response": "no",            yes | no
      "extra": "the one on the left"
    },
    "interpretations": {"1": [{"object": 1, "p": 0.7}, {"object": 2, "p": 0.3}]}
                                   without pointing: how each object's caption is understood
  }
The output is {"decision": {...}, "belief": {...}, "questions_asked": n, "decisions": k,
"reground": "..."}: the chosen action, the value of every action, the target distribution, each grasp
macro's first grasp, the updated belief and counters (copy them into the next step's input)."#;

/// `invigorate plan`'s input file (the appliance's plan task takes `appliance::planning::PlanInput`).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlanFile {
    pub policy: Policy,
    #[serde(default)]
    pub seed: u64,
    #[serde(default)]
    pub decisions: u64,
    #[serde(default)]
    pub questions_asked: usize,
    /// Open questions already answered in the episode.
    #[serde(default)]
    pub open_questions_asked: usize,
    #[serde(default)]
    pub belief: Option<Belief>,
    #[serde(default)]
    pub percept: Option<Percept>,
    #[serde(default)]
    pub answer: Option<Answer>,
    #[serde(default)]
    pub interpretations: BTreeMap<ObjectId, Vec<Interpretation>>,
}

#[derive(Debug, Serialize)]
pub struct PlanOutput {
    pub decision: Decision,
    pub belief: Belief,
    pub questions_asked: usize,
    pub decisions: u64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reground: Option<String>,
}

#[derive(clap::Args)]
#[command(after_help = FORMAT_HELP)]
pub struct PlanArgs {
    /// The input JSON file; standard input when absent or "-".
    #[arg(long)]
    belief: Option<PathBuf>,
    /// Planner constants (TOML); default: the built-in config/planner.toml.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Observation-model samples (JSON); default: the built-in config/observation-model.json.
    #[arg(long)]
    obs_model: Option<PathBuf>,
}

pub fn parse_input(text: &str) -> anyhow::Result<PlanFile> {
    let de = &mut serde_json::Deserializer::from_str(text);
    serde_path_to_error::deserialize(de).map_err(|e| {
        let path = e.path().to_string();
        anyhow::anyhow!("input.{path}: {}", e.into_inner())
    })
}

/// One planning step through the robot's own [`PlanningState`]: percept, then answer, then decide.
pub fn run_step(
    input: PlanFile,
    cfg: &invigorate_planner::PlannerConfig,
    model: &invigorate_planner::ObservationModel,
) -> anyhow::Result<PlanOutput> {
    let belief = input.belief.unwrap_or_default();
    belief.validate()?;
    let mut state = PlanningState {
        belief,
        questions_asked: input.questions_asked,
        open_questions_asked: input.open_questions_asked,
        decisions: input.decisions,
        ..PlanningState::with_model(input.policy, input.seed, model)
    };
    match &input.percept {
        Some(p) => state.observe(cfg, model, p, input.interpretations)?,
        None => state.interpretations = input.interpretations,
    }
    let reground = match &input.answer {
        Some(a) => state.answer(cfg, a)?,
        None => None,
    };
    let decision = state.decide(cfg)?;
    Ok(PlanOutput {
        decision,
        belief: state.belief,
        questions_asked: state.questions_asked,
        decisions: state.decisions,
        reground,
    })
}

pub fn run(args: PlanArgs) -> anyhow::Result<()> {
    let text = match args.belief.as_deref() {
        None => read_stdin()?,
        Some(p) if p.as_os_str() == "-" => read_stdin()?,
        Some(p) => {
            std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?
        }
    };
    let input = parse_input(&text)?;
    let cfg = defaults::planner_config(args.config.as_deref())?;
    let model = defaults::observation_model(args.obs_model.as_deref())?;
    let out = run_step(input, &cfg, &model)?;
    println!("{}", serde_json::to_string_pretty(&out)?);
    Ok(())
}

fn read_stdin() -> anyhow::Result<String> {
    let mut s = String::new();
    std::io::stdin()
        .read_to_string(&mut s)
        .context("reading standard input")?;
    Ok(s)
}

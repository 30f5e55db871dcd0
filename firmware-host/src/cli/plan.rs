//! `invigorate plan`: one planning step from a JSON file, for scripting and inspection.

use std::io::Read;
use std::path::PathBuf;

use anyhow::Context;

use invigorate::defaults;
use invigorate::plan_step::{parse_input, run_step};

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

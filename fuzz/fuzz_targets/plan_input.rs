//! `invigorate plan`'s JSON input, parsed and, when it parses, planned: one planning step of the
//! robot's own planner with the built-in constants and observation model. Any input is an answer
//! or an error, never a panic or a hang.
#![no_main]

use std::sync::OnceLock;

use invigorate::defaults;
use invigorate::plan_step::{parse_input, run_step};
use libfuzzer_sys::fuzz_target;

fn planner() -> &'static (
    invigorate_planner::PlannerConfig,
    invigorate_planner::ObservationModel,
) {
    static P: OnceLock<(
        invigorate_planner::PlannerConfig,
        invigorate_planner::ObservationModel,
    )> = OnceLock::new();
    P.get_or_init(|| {
        (
            defaults::planner_config(None).expect("built-in planner.toml"),
            defaults::observation_model(None).expect("built-in observation model"),
        )
    })
}

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(input) = parse_input(text) {
        // Bounded like the CLI's inputs are in practice: the planner's cost grows with objects.
        if input.percept.as_ref().is_some_and(|p| p.objects.len() > 12) {
            return;
        }
        let (cfg, model) = planner();
        let _ = run_step(input, cfg, model);
    }
});

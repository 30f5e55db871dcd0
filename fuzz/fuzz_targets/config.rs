//! Every config file the appliance reads, from text: the graph file (config/appliance.toml and the
//! robot's, with its Zenoh section turned into a Zenoh config), the planner's constants, the
//! observation-model samples, the Fetch's kinematics and the simulator's. The first byte picks one.
//! A bad file is an error, never a panic.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Some((&which, b)) = data.split_first() else {
        return;
    };
    let Ok(text) = std::str::from_utf8(b) else {
        return;
    };
    match which % 5 {
        0 => {
            if let Ok(c) = invigorate::appliance::ApplianceConfig::from_toml(text) {
                let _ = c.graph();
                let _ = c.zenoh.to_config();
            }
        }
        1 => {
            let _ = invigorate_planner::PlannerConfig::from_toml(text);
        }
        2 => {
            let _ = invigorate_planner::ObservationModel::from_json(text);
        }
        3 => {
            if let Ok(f) = invigorate_motion::kinematics::FetchConfig::from_toml(text) {
                let _ = invigorate_motion::Kinematics::new(f);
            }
        }
        _ => {
            let _ = invigorate_sim::config::SimConfig::from_toml(text);
        }
    }
});

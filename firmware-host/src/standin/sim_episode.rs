//! One episode of the appliance against the simulated Fetch, table and person in this process: two
//! Zenoh peers on loopback, the appliance's task graph on one, the simulated robot on the other.
//! What `invigorate demo` runs, and what the end-to-end tests drive.

use std::path::PathBuf;
use std::sync::Arc;

use anyhow::Context;
use invigorate_planner::Policy;
use invigorate_sim::episode::Case;
use invigorate_sim::language::Expr;
use invigorate_transport::ZenohSettings;

use crate::appliance::{ApplianceConfig, Clock, EpisodeSetup};
use crate::defaults;
use crate::standin::sim_robot::{SimFaults, SimOutcome, SimRobot};

/// One demo episode's set-up.
pub struct DemoSpec {
    pub seed: u64,
    pub say: Option<String>,
    pub policy: Policy,
    pub hard: bool,
    pub log: PathBuf,
    pub config: ApplianceConfig,
    pub port: u16,
    pub faults: SimFaults,
    pub panics: crate::appliance::InjectedPanics,
    pub print: bool,
    pub png_dir: Option<PathBuf>,
    /// See `EpisodeSetup::pictures`.
    pub pictures: bool,
    /// Answers come from standard input instead of the simulated person.
    pub interactive: bool,
    pub shutdown: Option<tokio::sync::watch::Receiver<bool>>,
    /// The networks boot loaded (reported in the readiness message).
    pub networks: Vec<crate::boot::NetworkReady>,
    /// The clock the appliance and the simulated robot share (`Clock::driven` for identical runs).
    pub clock: Clock,
    /// Endpoints the appliance listens on besides loopback `port` (a test's network namespace).
    pub listen_also: Vec<String>,
    /// See `EpisodeSetup::monitor_linger`.
    pub monitor_linger: std::time::Duration,
    /// See `EpisodeSetup::log_fails_after`.
    pub log_fails_after: Option<u64>,
    /// See `EpisodeSetup::live`.
    pub live: Option<std::sync::Arc<crate::appliance::live::LiveView>>,
    /// Where each planning step's task times go (`invigorate latency`).
    pub probe: Option<tokio::sync::mpsc::UnboundedSender<crate::appliance::StepTiming>>,
    /// Changes the generated table before the episode (the fault tests' out-of-reach target, empty
    /// table); given the scene and the person's target.
    pub arrange: Option<Arrange>,
    /// The simulated robot runs in another process (`invigorate sim-robot`), not in this one.
    pub robot_elsewhere: bool,
    /// The user the simulated robot (the bridge and the person's speech here) presents to an
    /// appliance whose config requires authentication.
    pub robot_auth: invigorate_transport::ZenohAuth,
    /// The simulated robot's motions take their trajectory's duration times this (0: at once).
    pub pace: f64,
}

pub type Arrange = Box<dyn FnOnce(&mut invigorate_sim::scene::Scene, u32) + Send>;

impl DemoSpec {
    /// The default demo of `seed` on `port`, logging to `log`.
    pub fn new(seed: u64, port: u16, log: PathBuf) -> anyhow::Result<Self> {
        Ok(DemoSpec {
            seed,
            say: None,
            policy: Policy::Full,
            hard: false,
            log,
            config: ApplianceConfig::load(None)?,
            port,
            faults: SimFaults::default(),
            panics: Default::default(),
            print: false,
            png_dir: None,
            pictures: false,
            interactive: false,
            shutdown: None,
            networks: vec![],
            clock: Clock::wall(),
            probe: None,
            listen_also: vec![],
            monitor_linger: std::time::Duration::ZERO,
            log_fails_after: None,
            live: None,
            arrange: None,
            robot_elsewhere: false,
            robot_auth: Default::default(),
            pace: 0.0,
        })
    }
}

/// The demo's table and person for `seed`: generated (Test A, or B if `hard`), or with the person
/// saying `say` (which must fit an object of the seed's scene).
pub fn demo_case(
    world: &invigorate_sim::episode::World,
    seed: u64,
    say: Option<&str>,
    hard: bool,
) -> anyhow::Result<Case> {
    Ok(match say {
        None => Case::generate(
            world,
            seed,
            0,
            if hard {
                invigorate_sim::Split::B
            } else {
                invigorate_sim::Split::A
            },
        ),
        Some(text) => {
            let base = Case::generate(world, seed, 0, invigorate_sim::Split::A);
            let expr = (1..=base.scene.objects.len() as u32)
                .flat_map(|id| Expr::candidates(&base.scene, id))
                .find(|e| e.text() == text.trim())
                .with_context(|| {
                    let names: Vec<String> = base
                        .scene
                        .objects
                        .iter()
                        .map(|o| format!("{} {}", o.colour, o.category))
                        .collect();
                    format!(
                        "'{text}' fits nothing the grammar knows in this scene (seed {seed}: {})",
                        names.join(", ")
                    )
                })?;
            Case::with_expression(world, seed, base.scene, expr).expect("the expression fits")
        }
    })
}

/// Runs one episode against the simulated robot in this process: two Zenoh peers on loopback.
/// Returns the appliance's report, what the simulated side saw, and the person's target.
pub async fn demo_episode(
    spec: DemoSpec,
) -> anyhow::Result<(crate::appliance::EpisodeReport, SimOutcome, u32)> {
    let DemoSpec {
        seed,
        say,
        policy,
        hard,
        log,
        mut config,
        port,
        faults,
        panics,
        print,
        png_dir,
        pictures,
        interactive,
        shutdown,
        networks,
        clock,
        probe,
        listen_also,
        monitor_linger,
        log_fails_after,
        live,
        arrange,
        robot_elsewhere,
        robot_auth,
        pace,
    } = spec;
    let mut faults = faults;
    faults.mute_human |= interactive;
    let say = say.as_deref();
    let world = Arc::new(crate::defaults::simulated_world(None, None, None)?);
    let mut case = demo_case(&world, seed, say, hard)?;
    if let Some(arrange) = arrange {
        arrange(&mut case.scene, case.human.target);
    }
    let target = case.human.target;
    config.zenoh.listen = vec![format!("tcp/127.0.0.1:{port}")];
    config.zenoh.listen.extend(listen_also);
    let appliance = config.zenoh.open().await?;
    let robot_session =
        ZenohSettings::peer_connecting_as(&format!("tcp/127.0.0.1:{port}"), robot_auth)
            .open()
            .await?;
    let mut robot = SimRobot::new(&case, faults, clock.clone());
    robot.pace = pace;
    let outcome = robot.outcome.clone();
    let motion = Arc::new(invigorate_motion::default_planner());
    let (stop_tx, stop_rx) = tokio::sync::watch::channel(false);
    let ns = config.zenoh.bridge_namespace.clone();
    // A robot elsewhere (`invigorate sim-robot` in another process) answers instead.
    let robot_task =
        (!robot_elsewhere).then(|| tokio::spawn(robot.run(robot_session.clone(), ns, stop_rx)));
    let expression = case.human.utterance.text();
    let setup = EpisodeSetup {
        seed,
        policy,
        log,
        planner: world.planner.clone(),
        model: world.model.clone(),
        motion,
        config,
        observation_model_json: defaults::OBSERVATION_MODEL_JSON.to_string(),
        panics,
        print,
        png_dir,
        pictures,
        shutdown: shutdown.unwrap_or_else(|| tokio::sync::watch::channel(false).1),
        networks,
        backend: crate::appliance::Backend::Simulated { world },
        clock,
        probe,
        monitor_linger,
        log_fails_after,
        live,
        progress: None,
    };
    if interactive {
        crate::standin::answers_from_terminal(
            robot_session.clone(),
            &setup.config.zenoh.bridge_namespace,
        );
        println!(
            "interactive: answer each question on the terminal (yes / no, optionally with a \
             description), and say anything (\"got it\") when the robot hands you the object"
        );
    }
    let report = crate::appliance::run_episode(appliance.clone(), setup, &expression).await;
    let _ = stop_tx.send(true);
    if let Some(t) = robot_task {
        let _ = t.await;
    }
    let _ = robot_session.close().await;
    let _ = appliance.close().await;
    let out = outcome.lock().expect("lock").clone();
    Ok((report?, out, target))
}

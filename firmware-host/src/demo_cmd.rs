//! `invigorate demo`, `monitor` and `replay`.

use std::path::PathBuf;
use std::sync::{Arc, Mutex};

use anyhow::Context;
use invigorate_msg::MonitorEvent;
use invigorate_planner::Policy;
use invigorate_sim::episode::Case;
use invigorate_sim::language::Expr;
use invigorate_transport::{keys, ZenohSettings};

use crate::appliance::planning::PlanningTask;
use crate::appliance::{record, ApplianceConfig, Clock, EpisodeEnd, EpisodeSetup, APPLIANCE_TOML};
use crate::defaults;
use crate::standin::sim_robot::{SimFaults, SimOutcome, SimRobot};

#[derive(clap::Args)]
pub struct DemoArgs {
    /// Seeds the scene, the person and the perception noise.
    #[arg(long, default_value_t = 7)]
    seed: u64,
    /// What the person says, e.g. "the cup under the box" (must fit an object of the scene; by default
    /// the simulated person chooses a target and describes it).
    #[arg(long)]
    say: Option<String>,
    #[arg(long, default_value = "full")]
    policy: String,
    /// Test B: the person picks the hardest target.
    #[arg(long)]
    hard: bool,
    /// The episode log (MCAP).
    #[arg(long, default_value = "out/demo/episode.mcap")]
    log: PathBuf,
    /// Appliance config (task graph, Zenoh); default: the built-in config/appliance.toml.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Zenoh port on 127.0.0.1 for this demo's two sessions.
    #[arg(long, default_value_t = 7447)]
    port: u16,
    /// Answer the robot's questions yourself on the terminal.
    #[arg(long)]
    interactive: bool,
}

pub fn appliance_config(path: Option<&std::path::Path>) -> anyhow::Result<ApplianceConfig> {
    match path {
        Some(p) => ApplianceConfig::from_toml(
            &std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?,
        ),
        None => ApplianceConfig::from_toml(APPLIANCE_TOML),
    }
}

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
    /// Answers come from standard input instead of the simulated person.
    pub interactive: bool,
    pub shutdown: Option<tokio::sync::watch::Receiver<bool>>,
    /// The networks boot loaded (reported in the readiness message).
    pub networks: Vec<crate::boot::NetworkReady>,
    /// The clock the appliance and the simulated robot share (`Clock::driven` for identical runs).
    pub clock: Clock,
}

impl DemoSpec {
    /// The default demo of `seed` on `port`, logging to `log`.
    pub fn new(seed: u64, port: u16, log: PathBuf) -> anyhow::Result<Self> {
        Ok(DemoSpec {
            seed,
            say: None,
            policy: Policy::Full,
            hard: false,
            log,
            config: appliance_config(None)?,
            port,
            faults: SimFaults::default(),
            panics: Default::default(),
            print: false,
            png_dir: None,
            interactive: false,
            shutdown: None,
            networks: vec![],
            clock: Clock::wall(),
        })
    }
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
        interactive,
        shutdown,
        networks,
        clock,
    } = spec;
    let mut faults = faults;
    faults.mute_human |= interactive;
    let say = say.as_deref();
    let world = Arc::new(crate::bench_cmd::world(None, None, None)?);
    let case = match say {
        None => Case::generate(
            &world,
            seed,
            0,
            if hard {
                invigorate_sim::Split::B
            } else {
                invigorate_sim::Split::A
            },
        ),
        Some(text) => {
            let base = Case::generate(&world, seed, 0, invigorate_sim::Split::A);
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
            Case::with_expression(&world, seed, base.scene, expr).expect("the expression fits")
        }
    };
    let target = case.human.target;
    config.zenoh.listen = vec![format!("tcp/127.0.0.1:{port}")];
    let appliance = config.zenoh.open().await?;
    let robot_session = ZenohSettings::peer_connecting_to(&format!("tcp/127.0.0.1:{port}"))
        .open()
        .await?;
    let outcome = Arc::new(Mutex::new(SimOutcome::default()));
    let motion = Arc::new(invigorate_motion::default_planner());
    let robot = SimRobot {
        scene: case.scene.clone(),
        human: case.human.clone(),
        kin: invigorate_motion::default_planner().kin,
        torso: motion.kin.cfg.poses.work_torso,
        arm: motion.kin.cfg.poses.tuck,
        held: None,
        faults,
        outcome: outcome.clone(),
        clock: clock.clone(),
    };
    let (stop_tx, stop_rx) = tokio::sync::watch::channel(false);
    let ns = config.zenoh.bridge_namespace.clone();
    let robot_task = tokio::spawn(robot.run(robot_session.clone(), ns, stop_rx));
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
        shutdown: shutdown.unwrap_or_else(|| tokio::sync::watch::channel(false).1),
        networks,
        backend: crate::appliance::Backend::Simulated { world },
        clock,
    };
    if interactive {
        crate::standin::answers_from_terminal(
            robot_session.clone(),
            &setup.config.zenoh.bridge_namespace,
        );
        println!("interactive: answer each question on the terminal (yes / no, optionally with a description)");
    }
    let report = crate::appliance::run_episode(appliance.clone(), setup, &expression).await;
    let _ = stop_tx.send(true);
    let _ = robot_task.await;
    let _ = robot_session.close().await;
    let _ = appliance.close().await;
    let out = outcome.lock().expect("lock").clone();
    Ok((report?, out, target))
}

pub async fn run_demo(a: DemoArgs) -> anyhow::Result<()> {
    let policy: Policy = a.policy.parse()?;
    // Boot: every weight file present and intact, each network loaded and run once.
    let nets = crate::boot::boot_and_report()?;
    if nets.detector.is_some() {
        println!("boot: the simulated table has no photographs, so the detector waits; the simulator's perception stands in");
    }
    let config = appliance_config(a.config.as_deref())?;
    let mut spec = DemoSpec::new(a.seed, a.port, a.log.clone())?;
    spec.say = a.say.clone();
    spec.policy = policy;
    spec.hard = a.hard;
    spec.config = config;
    spec.print = true;
    spec.png_dir = a.log.parent().map(|p| p.to_path_buf());
    spec.interactive = a.interactive;
    spec.networks = nets.ready.clone();
    spec.shutdown = Some(shutdown_on_signal());
    let (report, outcome, target) = demo_episode(spec).await?;
    let verdict = match (&report.end, outcome.handed_over) {
        (EpisodeEnd::HandedOver(_), Some(id)) if id == target => {
            format!("success: handed over object {id}, the person's target")
        }
        (EpisodeEnd::HandedOver(_), got) => {
            format!("failure: handed over {got:?}, the person meant object {target}")
        }
        (end, _) => format!("failure: {end:?} (the person meant object {target})"),
    };
    println!(
        "{verdict}; {} questions; log {}",
        report.questions,
        report.log.display()
    );
    Ok(())
}

/// A receiver that turns true on SIGINT or SIGTERM: the episode stops the robot and closes its log.
pub fn shutdown_on_signal() -> tokio::sync::watch::Receiver<bool> {
    let (stop_tx, stop_rx) = tokio::sync::watch::channel(false);
    tokio::spawn(async move {
        let mut term = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate())
            .expect("SIGTERM handler");
        tokio::select! {
            _ = tokio::signal::ctrl_c() => {}
            _ = term.recv() => {}
        }
        eprintln!("shutting down: stopping the robot and closing the episode log");
        let _ = stop_tx.send(true);
    });
    stop_rx
}

#[derive(clap::Args)]
pub struct MonitorArgs {
    /// The appliance's Zenoh endpoint.
    #[arg(long, default_value = "tcp/127.0.0.1:7447")]
    connect: String,
    /// Stop after this many messages (0: run until interrupted).
    #[arg(long, default_value_t = 0)]
    count: usize,
}

/// What the monitor shows: the latest of each stream.
#[derive(Default)]
struct MonitorView {
    objects: String,
    belief: String,
    decision: String,
    question: String,
    answer: String,
    health: String,
    end: String,
}

impl MonitorView {
    fn update(&mut self, ev: &MonitorEvent) {
        match ev {
            MonitorEvent::Ready {
                policy, perception, ..
            } => self.health = format!("ready: {policy}; {perception}"),
            MonitorEvent::Percept { step, objects } => {
                let list: Vec<String> = objects
                    .iter()
                    .map(|o| format!("#{} {}", o.id, o.label))
                    .collect();
                self.objects = format!("step {step}: {}", list.join(", "));
            }
            MonitorEvent::Belief { targets } => {
                let list: Vec<String> = targets
                    .iter()
                    .map(|g| {
                        let who = match g.goal {
                            invigorate_msg::Goal::Object(id) => format!("#{id}"),
                            invigorate_msg::Goal::Hidden => "hidden".into(),
                        };
                        format!("{who} {:.2}", g.p)
                    })
                    .collect();
                self.belief = list.join("  ");
            }
            MonitorEvent::Decision { action, value } => {
                self.decision = format!("{action:?} (value {value:.2})")
            }
            MonitorEvent::Question { text, .. } => self.question = text.clone(),
            MonitorEvent::Answer { text, .. } => self.answer = text.clone(),
            MonitorEvent::Timing {
                perceive_ms,
                plan_ms,
            } => self.health = format!("perceive {perceive_ms:.1} ms, plan {plan_ms:.1} ms"),
            MonitorEvent::Health(h) => self.health = format!("{h:?}"),
            MonitorEvent::End { end } => self.end = end.clone(),
        }
    }

    fn render(&self) -> String {
        format!(
            "objects : {}\nbelief  : {}\ndecision: {}\nquestion: {}\nanswer  : {}\nhealth  : {}\nend     : {}\n",
            self.objects, self.belief, self.decision, self.question, self.answer, self.health, self.end
        )
    }
}

/// Subscribes to the monitoring stream and shows it live: a redrawn panel on a terminal, one line per
/// message otherwise.
pub async fn run_monitor(a: MonitorArgs) -> anyhow::Result<()> {
    use std::io::IsTerminal;
    let session = ZenohSettings::peer_connecting_to(&a.connect).open().await?;
    let sub = session
        .declare_subscriber(format!("{}/**", keys::MONITOR_PREFIX))
        .await
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    eprintln!(
        "monitoring {}/** on {} (Ctrl-C to stop)",
        keys::MONITOR_PREFIX,
        a.connect
    );
    let live = std::io::stdout().is_terminal();
    let mut view = MonitorView::default();
    let mut n = 0;
    loop {
        tokio::select! {
            _ = tokio::signal::ctrl_c() => break,
            s = sub.recv_async() => {
                let Ok(s) = s else { break };
                let kind = s.key_expr().as_str().trim_start_matches(keys::MONITOR_PREFIX).trim_start_matches('/').to_string();
                let bytes = s.payload().to_bytes();
                let ev: MonitorEvent = match serde_json::from_slice(&bytes) {
                    Ok(v) => v,
                    Err(e) => {
                        eprintln!("[{kind}] malformed monitoring message: {e}");
                        continue;
                    }
                };
                view.update(&ev);
                if live {
                    print!("\x1b[2J\x1b[H{}", view.render());
                } else {
                    let body: String = String::from_utf8_lossy(&bytes).chars().take(300).collect();
                    println!("[{kind}] {body}");
                }
                n += 1;
                if a.count > 0 && n >= a.count {
                    break;
                }
            }
        }
    }
    let _ = session.close().await;
    Ok(())
}

#[derive(clap::Args)]
pub struct ReplayArgs {
    /// An episode log written by `invigorate demo` or `invigorate run`.
    log: PathBuf,
    /// Compare with this log's outputs instead of the log's own (two runs of one episode).
    #[arg(long)]
    against: Option<PathBuf>,
}

/// What a replay checked, and where it diverged.
pub struct ReplayReport {
    /// Steps replayed per task: (task, steps).
    pub replayed: Vec<(&'static str, usize)>,
    pub divergences: Vec<crate::runtime::Divergence>,
}

/// Stands in for the graph around the plan and act tasks: feeds each its recorded inputs, in
/// order, and compares what it says now with the recorded outputs (of `against`, if given).
pub fn replay(
    log: &std::path::Path,
    against: Option<&std::path::Path>,
) -> anyhow::Result<ReplayReport> {
    use crate::runtime::{task, Context, Task};
    let recorded = record::read_log(log)?;
    let expected = match against {
        Some(other) => record::read_log(other)?,
        None => record::read_log(log)?,
    };
    let header = &recorded.header;
    let model = invigorate_planner::ObservationModel::from_json(&header.observation_model)?;
    let mut plan = PlanningTask::new(
        header.planner_config.clone(),
        model,
        header.policy,
        header.seed,
        &header.expression,
    );
    // Replay needs no clock: neither task reads one.
    let ctx = Context {
        clock: Clock::driven(0),
    };
    let plan_inputs: Vec<_> = recorded.steps.iter().map(|s| s.input.clone()).collect();
    let mut divergences =
        task::replay(&mut plan, &ctx, &plan_inputs, &outputs_of(&expected.steps)?)?;
    let mut act = crate::appliance::act::Act {
        motion: Arc::new(invigorate_motion::default_planner()),
    };
    let act_inputs: Vec<_> = recorded.acts.iter().map(|a| a.input.clone()).collect();
    divergences.extend(task::replay(
        &mut act,
        &ctx,
        &act_inputs,
        &outputs_of(&expected.acts)?,
    )?);
    Ok(ReplayReport {
        replayed: vec![
            (PlanningTask::KIND.name(), plan_inputs.len()),
            (crate::appliance::act::Act::KIND.name(), act_inputs.len()),
        ],
        divergences,
    })
}

/// The outputs of recorded steps (`Recorded` without its input), as JSON.
fn outputs_of<T: serde::Serialize>(steps: &[T]) -> anyhow::Result<Vec<serde_json::Value>> {
    steps
        .iter()
        .map(|s| {
            let mut v = serde_json::to_value(s)?;
            if let Some(o) = v.as_object_mut() {
                o.remove("input");
            }
            Ok(v)
        })
        .collect()
}

pub fn run_replay(a: ReplayArgs) -> anyhow::Result<()> {
    let r = replay(&a.log, a.against.as_deref())?;
    let counts: Vec<String> = r
        .replayed
        .iter()
        .map(|(t, n)| format!("{t} {n} steps"))
        .collect();
    if r.divergences.is_empty() {
        println!(
            "{}: replayed {}; every output identical{}",
            a.log.display(),
            counts.join(", "),
            a.against
                .as_ref()
                .map(|o| format!(" to {}'s", o.display()))
                .unwrap_or_default()
        );
        Ok(())
    } else {
        for d in &r.divergences {
            println!("{d}");
        }
        anyhow::bail!(
            "{} steps differ (replayed {})",
            r.divergences.len(),
            counts.join(", ")
        )
    }
}

#[cfg(test)]
mod tests {
    use super::MonitorView;

    use invigorate_msg::MonitorEvent;

    #[test]
    fn the_monitor_panel_shows_the_latest_of_each_stream() {
        // The payloads as they travel: the monitor reads the JSON, not the Rust values.
        let parse = |s: &str| serde_json::from_str::<MonitorEvent>(s).unwrap();
        let mut v = MonitorView::default();
        v.update(&parse(
            r#"{"kind":"belief","targets":[{"goal":{"object":3},"p":0.75},{"goal":"hidden","p":0.25}]}"#,
        ));
        v.update(&parse(
            r#"{"kind":"question","object":3,"text":"Do you mean the red cup?","pointing":true}"#,
        ));
        v.update(&parse(r#"{"kind":"answer","object":3,"text":"yes"}"#));
        v.update(&parse(
            r#"{"kind":"percept","step":2,"objects":[{"id":3,"bbox":[0,0,9,9],"label":"cup","label_score":0.8,"caption":"the red cup"}]}"#,
        ));
        let r = v.render();
        assert!(r.contains("belief  : #3 0.75  hidden 0.25"), "{r}");
        assert!(r.contains("question: Do you mean the red cup?"));
        assert!(r.contains("answer  : yes"));
        assert!(r.contains("objects : step 2: #3 cup"), "{r}");
    }
}

//! `invigorate bench --photos DIR`: whole episodes on real photos through the same graph as `run`
//! (the photo as the head camera from the photo robot, every motion accepted), one per person's
//! expression and policy, with a scripted person who answers from the labels
//! (`invigorate::photo_bench`). Leave-one-photo-out by default: G-Net, its objectness, pair model and
//! category head retrained without the episode's photo, and the grounding observation model fitted
//! on the other photos' held-out scores only.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::Arc;

use anyhow::Context;
use invigorate::appliance::camera_run::CameraRun;
use invigorate::appliance::{ApplianceConfig, EpisodeEnd};
use invigorate::photo_bench::{self, Asked, Verdict};
use invigorate::standin::photo_robot::{inside, PhotoRobot, Removable};
use invigorate_gnet::data::Scene;
use invigorate_gnet::relate::{self, RelPhoto};
use invigorate_gnet::rnet::{RNet, RNetConfig};
use invigorate_gnet::{GNet, Grounding, TrainConfig, WordVectors};
use invigorate_planner::Policy;
use invigorate_vision::nanodet::Detector;
use serde::Serialize;

pub struct PhotoBenchArgs {
    pub photos: PathBuf,
    pub policies: Vec<Policy>,
    pub detector: PathBuf,
    pub words: PathBuf,
    pub weights_as_is: Option<PathBuf>,
    /// R-Net instead of the stacking rule.
    pub rnet: bool,
    /// R-Net's weights as they are (with `weights_as_is`).
    pub rnet_as_is: Option<PathBuf>,
    pub json: Option<PathBuf>,
    pub port: u16,
    pub seed: u64,
    /// G-Net members retrained per photo (`TrainConfig::members`).
    pub members: usize,
    /// The crop encoder's settings for retrained networks (weights as they are bring their own).
    pub crops: super::CropArgs,
    pub log: PathBuf,
}

#[derive(Clone, Debug, Serialize)]
struct Outcome {
    photo: String,
    expression: String,
    policy: String,
    success: bool,
    #[serde(flatten)]
    verdict: Verdict,
    questions: usize,
    /// Of the questions, open ones ("Which one do you mean?").
    open_questions: usize,
    /// Something lies on the target (obr.json): it must be cleared first.
    blocked: bool,
    /// Objects lying on the target that grasps took off the photo.
    cleared: usize,
    /// Grasps that set something lying on the target aside on purpose (`photo_bench::clearing_grasps`).
    clearing_grasps: usize,
    reward: f64,
    seconds: f64,
    /// Every grasp, for diagnosis.
    grasps: Vec<GraspSeen>,
}

/// A grasp as the judge saw it and where the gripper closed on the photo.
#[derive(Clone, Debug, Serialize)]
struct GraspSeen {
    bbox: [f64; 4],
    hand_over: bool,
    /// The image pixel below the gripper when it closed.
    closed_at: Option<[f64; 2]>,
    /// The labelled objects whose boxes hold that pixel (index and class).
    under_gripper: Vec<(usize, String)>,
}

#[derive(Clone, Debug, Default, Serialize)]
struct PolicyRow {
    episodes: usize,
    success: f64,
    questions: f64,
    open_questions: f64,
    reward: f64,
    wrong_hand_overs: usize,
    /// Episodes whose target has something lying on it, and the share of them that succeeded.
    blocked_episodes: usize,
    blocked_success: f64,
    /// Episodes in which the robot set something lying on the target aside on purpose.
    clearing_episodes: usize,
}

/// One photo's held-out samples: grounding scores of the meant and of other objects, and the open
/// question's (asked, resolved).
type Samples = (Vec<f64>, Vec<f64>, (usize, usize));

fn model_json(
    samples: &[&Samples],
    relation: Option<[Vec<[f64; 3]>; 3]>,
    source: String,
) -> anyhow::Result<String> {
    let (asked, resolved) = samples
        .iter()
        .fold((0, 0), |t, x| (t.0 + x.2 .0, t.1 + x.2 .1));
    let s = invigorate::defaults::camera_observation_samples(
        samples.iter().flat_map(|x| x.0.iter().copied()).collect(),
        samples.iter().flat_map(|x| x.1.iter().copied()).collect(),
        (asked > 0).then_some((asked, resolved)),
        relation,
        source,
    )?;
    Ok(serde_json::to_string(&s)?)
}

/// R-Net for each photo's episodes, and each photo's held-out relation outcomes (empty as they are).
fn relation_nets(
    a: &PhotoBenchArgs,
    scenes: &[Scene],
    photos: &[RelPhoto],
) -> anyhow::Result<BTreeMap<String, (RNet, Vec<relate::PairOutcome>)>> {
    if !a.rnet {
        return Ok(BTreeMap::new());
    }
    match &a.rnet_as_is {
        Some(w) => {
            let net = RNet::load(w)?;
            Ok(scenes
                .iter()
                .map(|s| (s.name.clone(), (net.clone(), vec![])))
                .collect())
        }
        None => {
            let base = RNetConfig {
                seed: a.seed,
                ..Default::default()
            };
            // Only the photos with episodes: the relation samples of each come from the others'.
            let with_episodes = |name: &str| {
                scenes
                    .iter()
                    .any(|s| s.name == name && !s.expressions.is_empty())
            };
            Ok(relate::held_out(scenes, photos, &base, with_episodes, |p| {
                eprintln!("  R-Net without {p}")
            })?
            .into_iter()
            .map(|h| (h.photo, (h.net, h.labelled)))
            .collect())
        }
    }
}

pub async fn run(a: PhotoBenchArgs) -> anyhow::Result<()> {
    let t0 = std::time::Instant::now();
    let detector = Arc::new(Detector::load(&a.detector)?);
    let words = WordVectors::load(&a.words)?;
    let lopo = a.weights_as_is.is_none();
    let as_is_crops = match &a.weights_as_is {
        Some(w) => GNet::load(w)?.config.crops,
        None => None,
    };
    let enc = a.crops.encoder(as_is_crops.as_ref())?;
    // Every photo's networks share the encoder the scenes were encoded with.
    let with_encoder = |g: Grounding| match &enc {
        Some((net, _)) => g.with_encoder(net.clone()),
        None => g,
    };
    let (mut scenes, rel_photos) = relate::load_encoded(
        &detector,
        enc.as_ref().map(|(n, c)| (n.as_ref(), c)),
        &a.photos,
        lopo,
    )?;
    a.crops.compose.refuse_with_weights_as_is(!lopo)?;
    let composed = a.crops.compose.build(
        &detector,
        enc.as_ref().map(|(n, c)| (n.as_ref(), c)),
        &scenes,
    )?;
    scenes.extend(composed);
    let rnets = relation_nets(&a, &scenes, &rel_photos)?;
    let photos: Vec<&Scene> = scenes
        .iter()
        .filter(|s| !s.mirrored && !s.expressions.is_empty())
        .collect();
    anyhow::ensure!(
        !photos.is_empty(),
        "no photo with people's expressions under {}",
        a.photos.display()
    );
    // The networks for each photo's episodes, and each photo's held-out grounding samples.
    let (how, nets, samples): (String, Vec<Arc<Grounding>>, Vec<Samples>) = match &a.weights_as_is {
        Some(w) => {
            let nets = photos
                .iter()
                .map(|p| {
                    let g = with_encoder(Grounding::new(GNet::load(w)?, words.clone()));
                    Ok(Arc::new(match rnets.get(&p.name) {
                        Some((r, _)) => g.with_rnet(r.clone()),
                        None => g,
                    }))
                })
                .collect::<anyhow::Result<Vec<_>>>()?;
            (
                format!(
                    "weights {} as they are, the built-in observation model{}",
                    w.display(),
                    invigorate::boot::in_sample_note(w, &a.photos)
                ),
                nets,
                vec![],
            )
        }
        None => {
            let cfg = a.crops.config(TrainConfig {
                seed: a.seed,
                members: a.members,
                ..Default::default()
            });
            let (samples, nets) = invigorate_gnet::eval::held_out(
                &scenes,
                &words,
                &cfg,
                |s| !s.expressions.is_empty(),
                |p| eprintln!("  trained without {p}"),
                |net, p| {
                    // The photo's held-out grounding samples, as `ground fit-model` takes them.
                    let e = invigorate_gnet::eval::expression_results(&net, p, &words, true)?;
                    let (pos, neg) = invigorate_gnet::eval::observation_samples(&e);
                    let open = invigorate_gnet::eval::open_question_counts(&e);
                    let g = with_encoder(Grounding::new(net, words.clone()));
                    Ok((
                        (pos, neg, open),
                        Arc::new(match rnets.get(&p.name) {
                            Some((r, _)) => g.with_rnet(r.clone()),
                            None => g,
                        }),
                    ))
                },
            )?
            .into_iter()
            .unzip();
            (
                "leave-one-photo-out: G-Net, objectness, pair model, category head (and with --rnet R-Net, its \
                 setting chosen by cross-validation inside the other photos) retrained without the episode's photo \
                 (and its mirror image); the grounding and relation observation model fitted on the other \
                 episode photos' held-out scores (networks that did see this photo made those)"
                    .to_string(),
                nets,
                samples,
            )
        }
    };
    let mut config = ApplianceConfig::load(None)?;
    config.zenoh.listen = vec![format!("tcp/127.0.0.1:{}", a.port)];
    config.zenoh.connect = vec![];
    let session = config.zenoh.open().await?;
    let ns = config.zenoh.bridge_namespace.clone();
    let planner = invigorate::defaults::planner_config(None)?;
    let mut outcomes: Vec<Outcome> = vec![];
    for (pi, (p, grounding)) in photos.iter().zip(nets).enumerate() {
        let photo = invigorate_vision::nanodet::preprocess::read_image(&p.path)?;
        let model = if lopo {
            let others: Vec<&Samples> = samples
                .iter()
                .enumerate()
                .filter(|(k, _)| *k != pi)
                .map(|(_, s)| s)
                .collect();
            let relation = (!rnets.is_empty()).then(|| {
                relate::observation_samples(
                    &rnets
                        .iter()
                        .filter(|(name, _)| **name != p.name)
                        .flat_map(|(_, (_, o))| o.clone())
                        .collect::<Vec<_>>(),
                )
            });
            Some(model_json(
                &others,
                relation,
                format!(
                    "bench --photos: held-out G-Net scores of every photo but {}",
                    p.name
                ),
            )?)
        } else {
            None
        };
        for (text, target) in &p.expressions {
            let target_box = p.objects[*target].feat.bbox;
            for &policy in &a.policies {
                let t = std::time::Instant::now();
                // What lies on the target can be taken off the photo by a grasp; what it lies on
                // stays in the picture.
                let mut robot = PhotoRobot::new(photo.clone(), None);
                robot.removable = p
                    .lying_on(*target)
                    .into_iter()
                    .map(|b| Removable {
                        bbox: p.objects[b].feat.bbox,
                        keep: photo_bench::beneath(p, b)
                            .into_iter()
                            .map(|k| p.objects[k].feat.bbox)
                            .collect(),
                    })
                    .collect();
                let removed = robot.removed.clone();
                let closed_at = robot.closed_at.clone();
                let (robot, stop, task) = robot.spawn(a.port, ns.clone()).await?;
                let person = tokio::spawn(photo_bench::scripted_person(
                    robot.clone(),
                    ns.clone(),
                    target_box,
                    invigorate_gnet::generate::describe(p, *target, text)
                        .unwrap_or_else(|| "I don't know".to_string()),
                    stop.subscribe(),
                ));
                let mut run = CameraRun::new(config.clone(), detector.clone(), text, a.log.clone());
                run.grounding = Some(grounding.clone());
                run.policy = policy;
                run.seed = a.seed;
                run.observation_model_json = model.clone();
                let report = run.run(session.clone()).await;
                let _ = stop.send(true);
                let _ = task.await;
                let _ = person.await;
                let _ = robot.close().await;
                let report = report.with_context(|| format!("{}: \"{text}\"", p.name))?;
                let (grasps, asked) = photo_bench::grasps_and_questions(&report.steps);
                let questions = asked.len();
                let mut reward: f64 = asked
                    .iter()
                    .map(|a| match a {
                        Asked::Pointing => planner.ask_reward_pointing,
                        Asked::Plain => planner.ask_reward_plain,
                        Asked::Open => planner.ask_reward_open,
                    })
                    .sum();
                let open_questions = asked.iter().filter(|a| **a == Asked::Open).count();
                let ended = match &report.end {
                    EpisodeEnd::HandedOver(_) => "handed over".to_string(),
                    other => format!("{other:?}"),
                };
                let verdict = photo_bench::judge(p, *target, &grasps, &ended);
                let taken_off = removed.lock().map(|r| r.len()).unwrap_or(0);
                // Each grasp closes the gripper once, in the same order.
                let closed_at = closed_at.lock().map(|c| c.clone()).unwrap_or_default();
                let grasps_seen = grasps
                    .iter()
                    .enumerate()
                    .map(|(k, g)| {
                        let at = closed_at.get(k).copied();
                        GraspSeen {
                            bbox: g.bbox,
                            hand_over: g.hand_over,
                            closed_at: at,
                            under_gripper: at
                                .map(|[u, v]| {
                                    p.objects
                                        .iter()
                                        .enumerate()
                                        .filter(|(_, o)| inside(&o.feat.bbox, u, v))
                                        .map(|(i, o)| (i, o.class.clone()))
                                        .collect()
                                })
                                .unwrap_or_default(),
                        }
                    })
                    .collect();
                if !verdict.success() {
                    reward += planner.fail_reward;
                }
                let o = Outcome {
                    photo: p.name.clone(),
                    expression: text.clone(),
                    policy: policy_name(&policy),
                    success: verdict.success(),
                    verdict,
                    questions,
                    open_questions,
                    blocked: !p.lying_on(*target).is_empty(),
                    cleared: taken_off,
                    clearing_grasps: photo_bench::clearing_grasps(p, *target, &grasps),
                    reward,
                    seconds: t.elapsed().as_secs_f64(),
                    grasps: grasps_seen,
                };
                eprintln!(
                    "  {} \"{}\" {}: {:?}, {} questions, {} cleared",
                    o.photo, o.expression, o.policy, o.verdict, o.questions, o.cleared
                );
                outcomes.push(o);
            }
        }
    }
    let _ = session.close().await;
    print_and_write(&a, &how, &outcomes, t0.elapsed().as_secs_f64())
}

fn policy_name(p: &Policy) -> String {
    serde_json::to_value(p)
        .ok()
        .and_then(|v| v.as_str().map(str::to_string))
        .unwrap_or_else(|| format!("{p:?}"))
}

fn print_and_write(
    a: &PhotoBenchArgs,
    how: &str,
    outcomes: &[Outcome],
    seconds: f64,
) -> anyhow::Result<()> {
    println!("Whole episodes on {}: {how}\n", a.photos.display());
    println!("| photo | expression | policy | outcome | questions (open) | cleared | reward |");
    println!("|---|---|---|---|---:|---:|---:|");
    for o in outcomes {
        println!(
            "| {} | {} | {} | {} | {} ({}) | {} | {:.0} |",
            o.photo,
            o.expression,
            o.policy,
            serde_json::to_value(&o.verdict)?["verdict"]
                .as_str()
                .unwrap_or("?"),
            o.questions,
            o.open_questions,
            o.cleared,
            o.reward
        );
    }
    let mut rows = serde_json::Map::new();
    println!(
        "\n| policy | episodes | success | questions per episode (open) | reward | wrong hand-overs | blocked targets: episodes, success | episodes clearing on purpose |"
    );
    println!("|---|---:|---:|---:|---:|---:|---:|---:|");
    for p in &a.policies {
        let mine: Vec<&Outcome> = outcomes
            .iter()
            .filter(|o| o.policy == policy_name(p))
            .collect();
        let n = mine.len().max(1) as f64;
        let row = PolicyRow {
            episodes: mine.len(),
            success: mine.iter().filter(|o| o.success).count() as f64 / n,
            questions: mine.iter().map(|o| o.questions as f64).sum::<f64>() / n,
            open_questions: mine.iter().map(|o| o.open_questions as f64).sum::<f64>() / n,
            reward: mine.iter().map(|o| o.reward).sum::<f64>() / n,
            wrong_hand_overs: mine
                .iter()
                .filter(|o| matches!(o.verdict, Verdict::WrongObject { .. } | Verdict::Unlabelled))
                .count(),
            blocked_episodes: mine.iter().filter(|o| o.blocked).count(),
            blocked_success: mine.iter().filter(|o| o.blocked && o.success).count() as f64
                / mine.iter().filter(|o| o.blocked).count().max(1) as f64,
            clearing_episodes: mine.iter().filter(|o| o.clearing_grasps > 0).count(),
        };
        println!(
            "| {} | {} | {:.3} | {:.2} ({:.2}) | {:.2} | {} | {}, {:.3} | {} |",
            policy_name(p),
            row.episodes,
            row.success,
            row.questions,
            row.open_questions,
            row.reward,
            row.wrong_hand_overs,
            row.blocked_episodes,
            row.blocked_success,
            row.clearing_episodes
        );
        rows.insert(policy_name(p), serde_json::to_value(&row)?);
    }
    println!("\n{seconds:.0} s");
    if let Some(path) = &a.json {
        let json = serde_json::json!({"how": how, "policies": rows, "outcomes": outcomes});
        std::fs::write(path, serde_json::to_string_pretty(&json)? + "\n")
            .with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}

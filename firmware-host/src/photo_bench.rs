//! The rules of whole episodes on a labelled photo (`invigorate bench --photos`): the scripted
//! person's answers and what each grasp means for the episode.
//!
//! - A question about a candidate whose box covers the target (IoU >= 0.5) is answered yes, any
//!   other no.
//! - A grasp of the target with nothing on it (obr.json) that hands it over succeeds.
//! - A grasp (not a hand-over) of something lying on the target (or on what lies on it) clears it:
//!   the photo robot paints it out of the photo (`standin::photo_robot::erase`; the cloud is a flat
//!   table either way) and the episode goes on.
//! - Any other grasp, or a grasp of the target while something lies on it, fails.

use std::collections::BTreeMap;

use invigorate_gnet::data::{Rel, Scene};
use invigorate_msg::{Action, MonitorEvent};
use invigorate_transport::{keys, ros1};

use crate::appliance::planning::{PlanInput, StepRecord};
use invigorate_vision::pool::iou;
use serde::Serialize;

/// How a question was put.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Asked {
    Pointing,
    Plain,
    /// "Which one do you mean?"
    Open,
}

/// What an episode's planning steps did: each grasp with the grasped candidate's box in the
/// percept before it, and how each question was asked.
pub fn grasps_and_questions(steps: &[StepRecord]) -> (Vec<Grasp>, Vec<Asked>) {
    let (mut boxes, mut grasps, mut questions) = (BTreeMap::new(), vec![], vec![]);
    for s in steps {
        match &s.input {
            PlanInput::Percept { observation } => {
                boxes = observation.objects.iter().map(|o| (o.id, o.bbox)).collect();
            }
            PlanInput::Answer { question, .. } => questions.push(if question.pointing {
                Asked::Pointing
            } else {
                Asked::Plain
            }),
            PlanInput::OpenAnswer { .. } => questions.push(Asked::Open),
            PlanInput::Acted {
                action: Action::Grasp {
                    object, hand_over, ..
                },
                ..
            } => grasps.extend(boxes.get(object).map(|b| Grasp {
                bbox: *b,
                hand_over: *hand_over,
            })),
            PlanInput::Acted { .. } => {}
        }
    }
    (grasps, questions)
}

/// A box covers a labelled object at this IoU.
pub const COVERS_IOU: f64 = 0.5;

/// A grasp the robot made: the grasped candidate's box in the image, and whether it was handed over.
#[derive(Clone, Debug, PartialEq)]
pub struct Grasp {
    pub bbox: [f64; 4],
    pub hand_over: bool,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(rename_all = "snake_case", tag = "verdict")]
pub enum Verdict {
    HandedOverTarget,
    /// Handed over (or grasped) a labelled object other than the target and not on it.
    WrongObject {
        class: String,
    },
    /// Grasped the target while something lay on it.
    TargetUnderAnother {
        on_it: String,
    },
    /// The grasped box covers no labelled object.
    Unlabelled,
    /// The episode ended without a deciding grasp: gave up, nothing seen, "it isn't here", a safe
    /// stop.
    Ended {
        reason: String,
    },
}

impl Verdict {
    pub fn success(&self) -> bool {
        *self == Verdict::HandedOverTarget
    }
}

/// The scripted person's reply to a question about the candidate with box `asked`.
pub fn answer(asked: Option<[f64; 4]>, target: [f64; 4]) -> &'static str {
    match asked {
        Some(b) if iou(&b, &target) >= COVERS_IOU => "yes",
        _ => "no",
    }
}

/// The labelled object a box covers best (IoU >= 0.5), if any.
pub fn covered(scene: &Scene, bbox: [f64; 4]) -> Option<usize> {
    scene
        .objects
        .iter()
        .enumerate()
        .map(|(k, o)| (k, iou(&o.feat.bbox, &bbox)))
        .filter(|(_, v)| *v >= COVERS_IOU)
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(k, _)| k)
}

/// The labelled objects `i` lies on, and what those lie on, and so on, topmost first: each before
/// everything it lies on (what shows first once `i` is gone).
pub fn beneath(scene: &Scene, i: usize) -> Vec<usize> {
    let mut left = scene.stacked(i, |rel, t, j| rel[t][j] == Rel::On);
    let Some(rel) = &scene.relations else {
        return left;
    };
    let mut out = Vec::with_capacity(left.len());
    while !left.is_empty() {
        // Nothing else left lies on it (the first left where obr.json has a cycle).
        let top = left
            .iter()
            .position(|&k| !left.iter().any(|&o| o != k && rel[o][k] == Rel::On))
            .unwrap_or(0);
        out.push(left.remove(top));
    }
    out
}

/// The grasps that took something lying on the target aside on purpose (no hand-over): the robot
/// clearing a blocker it believed in, whatever the episode came to.
pub fn clearing_grasps(scene: &Scene, target: usize, grasps: &[Grasp]) -> usize {
    let blockers = scene.lying_on(target);
    grasps
        .iter()
        .filter(|g| !g.hand_over && covered(scene, g.bbox).is_some_and(|k| blockers.contains(&k)))
        .count()
}

/// What the episode's grasps, in order, come to; `ended` says why an episode without a deciding
/// grasp stopped. A clearing grasp (no hand-over) of something lying on the target takes it off
/// the table (the photo robot paints it out) and the episode goes on.
pub fn judge(scene: &Scene, target: usize, grasps: &[Grasp], ended: &str) -> Verdict {
    let mut blockers = scene.lying_on(target);
    for g in grasps {
        let Some(k) = covered(scene, g.bbox) else {
            return Verdict::Unlabelled;
        };
        if k == target {
            return match blockers.first() {
                Some(&b) => Verdict::TargetUnderAnother {
                    on_it: scene.objects[b].class.clone(),
                },
                None if g.hand_over => Verdict::HandedOverTarget,
                None => Verdict::Ended {
                    reason: "moved the target without handing it over".into(),
                },
            };
        }
        if blockers.contains(&k) && !g.hand_over {
            blockers.retain(|&b| b != k);
            continue;
        }
        return Verdict::WrongObject {
            class: scene.objects[k].class.clone(),
        };
    }
    Verdict::Ended {
        reason: ended.to_string(),
    }
}

/// A question as the monitor showed it: the candidate asked about (None for the open question),
/// the words, and whether the robot pointed.
pub type Heard = (Option<u32>, String, bool);

/// The scripted person on the robot's own keys: it watches the monitor for what the robot sees and
/// asks, and answers each question from the labels; on `stop`, the questions it answered.
pub async fn scripted_person(
    session: zenoh::Session,
    namespace: String,
    target: [f64; 4],
    description: String,
    mut stop: tokio::sync::watch::Receiver<bool>,
) -> anyhow::Result<Vec<Heard>> {
    let monitor = session
        .declare_subscriber(format!("{}/**", keys::MONITOR_PREFIX))
        .await
        .map_err(|e| anyhow::anyhow!("scripted person: {e}"))?;
    // What the robot says: the person takes what it holds out to them.
    let said = session
        .declare_subscriber(keys::ros_key(ros1::STRING, &namespace, keys::SAY))
        .await
        .map_err(|e| anyhow::anyhow!("scripted person: {e}"))?;
    let answer_key = keys::ros_key(ros1::STRING, &namespace, keys::ANSWER);
    let mut boxes: BTreeMap<u32, [f64; 4]> = BTreeMap::new();
    let mut heard = vec![];
    loop {
        tokio::select! {
            _ = stop.changed() => return Ok(heard),
            Ok(s) = said.recv_async() => {
                if ros1::decode_string(&s.payload().to_bytes()).is_ok_and(|t| t == crate::appliance::hand_over::OFFER) {
                    session
                        .put(&answer_key, ros1::encode_string("thank you"))
                        .await
                        .map_err(|e| anyhow::anyhow!("scripted person: {e}"))?;
                }
            }
            s = monitor.recv_async() => {
                let Ok(s) = s else { return Ok(heard) };
                match serde_json::from_slice::<MonitorEvent>(&s.payload().to_bytes()) {
                    Ok(MonitorEvent::Percept { objects, .. }) => {
                        boxes = objects.iter().map(|o| (o.id, o.bbox)).collect();
                    }
                    Ok(MonitorEvent::Question { object, text, pointing }) => {
                        let reply = match object {
                            Some(o) => answer(boxes.get(&o).copied(), target),
                            // "Which one do you mean?": a description from the labels.
                            None => description.as_str(),
                        };
                        heard.push((object, text, pointing));
                        session
                            .put(&answer_key, ros1::encode_string(reply))
                            .await
                            .map_err(|e| anyhow::anyhow!("scripted person: {e}"))?;
                    }
                    _ => {}
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use invigorate_gnet::data::Object;

    fn obj(class: &str, bbox: [f64; 4]) -> Object {
        Object::boxed(class, bbox, [0.0; 11])
    }

    /// A remote under a book under a cup; a knife beside them.
    fn table() -> Scene {
        let objects = vec![
            obj("remote", [100.0, 100.0, 300.0, 160.0]),
            obj("notebook", [90.0, 80.0, 320.0, 200.0]),
            obj("cup", [150.0, 60.0, 220.0, 140.0]),
            obj("knife", [500.0, 100.0, 600.0, 130.0]),
        ];
        // The book on the remote, the cup on the book.
        Scene::labelled(objects, &[(1, 0), (2, 1)])
    }

    #[test]
    fn grasps_are_judged_by_the_labels_and_what_lies_on_what() {
        let s = table();
        let g = |b: [f64; 4], hand_over| Grasp { bbox: b, hand_over };
        assert_eq!(s.lying_on(0), vec![1, 2]);
        assert!(s.lying_on(3).is_empty());
        // The knife, free: handed over, success; a box a little off still covers it.
        let knife = g([505.0, 98.0, 598.0, 133.0], true);
        assert_eq!(
            judge(&s, 3, std::slice::from_ref(&knife), ""),
            Verdict::HandedOverTarget
        );
        // The remote under the book: grasping it fails, naming what lay on it.
        let remote = g([100.0, 100.0, 300.0, 160.0], true);
        assert_eq!(
            judge(&s, 0, &[remote], ""),
            Verdict::TargetUnderAnother {
                on_it: "notebook".into()
            }
        );
        // The cup on the book on the remote: clearing it, then the book, frees the remote.
        let cup = g([150.0, 60.0, 220.0, 140.0], false);
        let book = g([90.0, 80.0, 320.0, 200.0], false);
        let remote_out = g([100.0, 100.0, 300.0, 160.0], true);
        assert_eq!(
            judge(&s, 0, &[cup.clone(), book.clone(), remote_out.clone()], ""),
            Verdict::HandedOverTarget
        );
        assert_eq!(
            clearing_grasps(&s, 0, &[cup.clone(), book.clone(), remote_out.clone()]),
            2
        );
        // A wrong object set aside is no clearing, nor the cup handed over.
        assert_eq!(
            clearing_grasps(&s, 0, &[knife.clone(), g(cup.bbox, true)]),
            0
        );
        // The cup cleared but the book still on it: grasping the remote fails.
        assert_eq!(
            judge(&s, 0, &[cup.clone(), remote_out], ""),
            Verdict::TargetUnderAnother {
                on_it: "notebook".into()
            }
        );
        // A clearing and then nothing decisive: the episode's own end.
        assert_eq!(
            judge(&s, 0, std::slice::from_ref(&cup), "gave up"),
            Verdict::Ended {
                reason: "gave up".into()
            }
        );
        // What the cup lies on, the book first (it shows where the cup was), then the remote.
        assert_eq!(beneath(&s, 2), vec![1, 0]);
        // A cup standing on a tray and on the book lying on that tray: the book shows first.
        let tray = Scene::labelled(
            vec![
                obj("tray", [0.0, 0.0, 400.0, 300.0]),
                obj("notebook", [50.0, 50.0, 250.0, 200.0]),
                obj("cup", [200.0, 100.0, 280.0, 180.0]),
            ],
            &[(2, 1), (2, 0), (1, 0)],
        );
        assert_eq!(beneath(&tray, 2), vec![1, 0]);
        assert!(beneath(&s, 3).is_empty());
        // Handing the cup over as if it were the remote is a wrong hand-over, not a clearing.
        assert_eq!(
            judge(&s, 0, &[g(cup.bbox, true)], ""),
            Verdict::WrongObject {
                class: "cup".into()
            }
        );
        // The knife when the remote was meant: wrong; a box over nothing labelled: unlabelled.
        assert_eq!(
            judge(&s, 0, &[knife], ""),
            Verdict::WrongObject {
                class: "knife".into()
            }
        );
        assert_eq!(
            judge(&s, 3, &[g([0.0, 300.0, 50.0, 350.0], true)], ""),
            Verdict::Unlabelled
        );
        assert_eq!(
            judge(&s, 3, &[], "gave up"),
            Verdict::Ended {
                reason: "gave up".into()
            }
        );
        // The person: yes only for a box covering the target.
        assert_eq!(
            answer(Some([505.0, 98.0, 598.0, 133.0]), s.objects[3].feat.bbox),
            "yes"
        );
        assert_eq!(
            answer(Some(s.objects[0].feat.bbox), s.objects[3].feat.bbox),
            "no"
        );
        assert_eq!(answer(None, s.objects[3].feat.bbox), "no");
    }
}

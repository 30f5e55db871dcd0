//! `invigorate monitor`: the appliance's monitoring stream (belief, decisions, questions, health), live.
//! With `--foxglove PORT` it also serves the appliance's episode log, mirrored over Zenoh, as a
//! Foxglove live view (every channel of the log, read-only), for a viewer on this machine. With
//! `--speak` it speaks for the person: each line typed is their answer (a login with the speech
//! role on the robot profile).

use invigorate_msg::MonitorEvent;
use invigorate_transport::{keys, ZenohSettings};

#[derive(clap::Args)]
pub struct MonitorArgs {
    /// The appliance's Zenoh endpoint.
    #[arg(long, default_value = "tcp/127.0.0.1:7447")]
    connect: String,
    /// Stop after this many messages (0: run until interrupted).
    #[arg(long, default_value_t = 0)]
    count: usize,
    /// Serve the episode's log channels as a Foxglove live view on this port.
    #[arg(long)]
    foxglove: Option<u16>,
    /// The address the live view listens on.
    #[arg(long, default_value = "127.0.0.1")]
    foxglove_host: String,
    /// Speak for the person: each line typed goes out as their answer ("yes", "no, the red one",
    /// "got it" at the hand-over). On the robot profile the login needs the speech role.
    #[arg(long)]
    speak: bool,
    /// zenoh-bridge-ros1's key namespace (the graph file's `bridge_namespace`), for --speak.
    #[arg(long, default_value = "")]
    namespace: String,
    #[command(flatten)]
    login: super::LoginArgs,
}

/// What the monitor shows: the latest of each stream.
#[derive(Default)]
struct MonitorView {
    request: String,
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
            MonitorEvent::Request {
                text,
                resolved,
                unknown,
            } => {
                let mut s = format!("\"{text}\"");
                for (w, k) in resolved {
                    s += &format!("; '{w}' read as '{k}'");
                }
                if !unknown.is_empty() {
                    s += &format!("; not understood (left out): {}", unknown.join(", "));
                }
                self.request = s;
            }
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
            "request : {}\nobjects : {}\nbelief  : {}\ndecision: {}\nquestion: {}\nanswer  : {}\nhealth  : {}\nend     : {}\n",
            self.request,
            self.objects, self.belief, self.decision, self.question, self.answer, self.health, self.end
        )
    }
}

/// Subscribes to the monitoring stream and shows it live: a redrawn panel on a terminal, one line per
/// message otherwise.
pub async fn run_monitor(a: MonitorArgs) -> anyhow::Result<()> {
    use std::io::IsTerminal;
    let session = ZenohSettings::peer_connecting_as(&a.connect, a.login.auth())
        .open()
        .await?;
    let mut feed = invigorate::monitor_feed::MonitorFeed::open(session.clone()).await?;
    let relayed = match a.foxglove {
        Some(port) => {
            let live = invigorate::appliance::live::LiveView::start(&a.foxglove_host, port).await?;
            let relay = live.relay(&session).await?;
            eprintln!(
                "live view (Foxglove WebSocket) of {}/** on ws://{}:{}",
                keys::LOG_PREFIX,
                a.foxglove_host,
                live.port()
            );
            Some((live, relay))
        }
        None => None,
    };
    eprintln!(
        "monitoring {}/** on {} (Ctrl-C to stop; an episode already running is shown from its start)",
        keys::MONITOR_PREFIX,
        a.connect
    );
    let (speaker, mut typed) = if a.speak {
        let speaker = invigorate::speaker::Speaker::open(&session, &a.namespace).await?;
        if speaker
            .heard_within(std::time::Duration::from_secs(3))
            .await
        {
            eprintln!("speaking for the person: each line typed is their answer");
        } else {
            eprintln!("warning: {}", invigorate::speaker::NOT_HEARD);
        }
        (Some(speaker), Some(invigorate::speaker::stdin_lines()))
    } else {
        (None, None)
    };
    let live = std::io::stdout().is_terminal();
    let mut view = MonitorView::default();
    let mut n = 0;
    loop {
        tokio::select! {
            _ = tokio::signal::ctrl_c() => break,
            Some(line) = async { typed.as_mut()?.recv().await }, if typed.is_some() => {
                let speaker = speaker.as_ref().expect("a speaker where lines are read");
                if !speaker.heard().await {
                    eprintln!("warning: {}", invigorate::speaker::NOT_HEARD);
                }
                speaker.answer(&line).await?;
                view.answer = format!("{} (said here)", line.trim());
            }
            e = feed.next() => {
                let Some(e) = e else { break };
                let ev: MonitorEvent = match serde_json::from_slice(&e.payload) {
                    Ok(v) => v,
                    Err(err) => {
                        eprintln!("[{}] malformed monitoring message: {err}", e.kind);
                        continue;
                    }
                };
                view.update(&ev);
                if live {
                    print!("\x1b[2J\x1b[H{}", view.render());
                } else {
                    let body: String = String::from_utf8_lossy(&e.payload).chars().take(300).collect();
                    println!("[{}] {body}", e.kind);
                }
                n += 1;
                if a.count > 0 && n >= a.count {
                    break;
                }
            }
        }
    }
    drop(feed);
    if let Some((live, relay)) = relayed {
        use std::sync::atomic::Ordering::Relaxed;
        eprintln!(
            "live view: {} messages served, {} left out (no such channel here)",
            relay.relayed.load(Relaxed),
            relay.ignored.load(Relaxed)
        );
        live.stop();
    }
    let _ = session.close().await;
    Ok(())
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

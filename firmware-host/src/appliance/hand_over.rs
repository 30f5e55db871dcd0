//! The hand-over: the arm holds the object out and the gripper opens only once the person has it.
//! The Fetch has no wrist force sensor to feel a hand take the object, so the robot says it, then
//! waits for the person to say so (any answer: "got it", "thanks") or for the configured hold time,
//! counting down aloud before it lets go.

use std::future::Future;
use std::time::Duration;

use invigorate_transport::ros1;
use tokio::sync::watch;
use zenoh::handlers::FifoChannelHandler;
use zenoh::pubsub::Subscriber;
use zenoh::sample::Sample;

/// What the robot says as it holds the object out.
pub const OFFER: &str = "Here you go. Please take it, and tell me when you have it.";
/// Said just before the gripper opens without an answer.
pub const LETTING_GO: &str = "Letting go now.";

/// Why the gripper may open.
#[derive(Clone, Debug, PartialEq)]
pub enum Released {
    /// The person answered: they have it.
    Taken(String),
    /// Nobody answered within the hold time.
    HoldOver,
    /// SIGINT/SIGTERM while holding: the gripper stays closed.
    ShutDown,
}

/// The countdown said while nobody answers, as (when after the offer, what): the last whole
/// seconds of the hold, at most three ("3", "2", "1"), then `LETTING_GO` at its end.
pub fn countdown(hold: Duration) -> Vec<(Duration, String)> {
    let n = hold.as_secs().min(3);
    let mut lines: Vec<(Duration, String)> = (1..=n)
        .rev()
        .map(|k| (hold - Duration::from_secs(k), format!("{k}.")))
        .collect();
    if let Some(first) = lines.first_mut() {
        first.1 = format!("I will let go in {n}.");
    }
    lines.push((hold, LETTING_GO.to_string()));
    lines
}

/// Holds the object out after `OFFER` has been said: returns at the person's first well-formed
/// answer, or after the hold time with the countdown said, or at a shutdown. Answers given
/// before the offer must have been drained by the caller. `log` gets each line said or heard.
pub async fn hold_out<S, F>(
    answers: &Subscriber<FifoChannelHandler<Sample>>,
    hold: Duration,
    shutdown: &mut watch::Receiver<bool>,
    mut say: S,
    log: &mut (dyn FnMut(String) + Send),
) -> anyhow::Result<Released>
where
    S: FnMut(String) -> F,
    F: Future<Output = anyhow::Result<()>>,
{
    let start = tokio::time::Instant::now();
    let mut lines = countdown(hold).into_iter().peekable();
    loop {
        let next_at = lines.peek().map(|(t, _)| start + *t);
        let next = async {
            match next_at {
                Some(t) => tokio::time::sleep_until(t).await,
                None => std::future::pending().await,
            }
        };
        tokio::select! {
            got = answers.recv_async() => {
                let s = got.map_err(|e| anyhow::anyhow!("answer stream closed: {e}"))?;
                match ros1::decode_string(&s.payload().to_bytes()) {
                    Ok(t) => {
                        log(format!("  person: \"{t}\" (has the object)"));
                        return Ok(Released::Taken(t));
                    }
                    Err(e) => log(format!("  dropping a malformed answer: {e}")),
                }
            }
            _ = next => {
                let (_, line) = lines.next().expect("a line was due");
                log(format!("  robot: \"{line}\""));
                say(line.clone()).await?;
                if line == LETTING_GO {
                    return Ok(Released::HoldOver);
                }
            }
            Ok(()) = shutdown.changed() => {
                if *shutdown.borrow() {
                    return Ok(Released::ShutDown);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_countdown_says_the_last_seconds_of_the_hold_then_lets_go() {
        let s = Duration::from_secs;
        assert_eq!(
            countdown(s(10)),
            vec![
                (s(7), "I will let go in 3.".to_string()),
                (s(8), "2.".to_string()),
                (s(9), "1.".to_string()),
                (s(10), LETTING_GO.to_string()),
            ]
        );
        // A hold shorter than three seconds counts down what it has.
        assert_eq!(
            countdown(Duration::from_millis(2500)),
            vec![
                (
                    Duration::from_millis(500),
                    "I will let go in 2.".to_string()
                ),
                (Duration::from_millis(1500), "1.".to_string()),
                (Duration::from_millis(2500), LETTING_GO.to_string()),
            ]
        );
        assert_eq!(
            countdown(Duration::from_millis(300)),
            vec![(Duration::from_millis(300), LETTING_GO.to_string())]
        );
    }
}

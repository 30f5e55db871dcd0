//! What an input task (camera-in, joints-in) has received: how many messages and when. Shared by
//! every incarnation of the task and the episode, which holds it to the graph file's `rate_hz` and
//! `deadline_ms`: a camera that falls silent is named as the reason, and a stream slower than half
//! its declared rate is reported.

use std::sync::Mutex;
use std::time::{Duration, Instant};

#[derive(Debug, Default)]
pub struct InputMeter(Mutex<Seen>);

#[derive(Debug, Default, Clone, Copy)]
struct Seen {
    count: u64,
    /// Messages that did not decode: dropped, and not counted as the stream being heard.
    malformed: u64,
    first: Option<Instant>,
    last: Option<Instant>,
}

impl InputMeter {
    /// A message came now.
    pub fn saw(&self) {
        self.saw_at(Instant::now());
    }

    pub fn saw_at(&self, t: Instant) {
        let mut s = self.0.lock().expect("meter lock");
        s.count += 1;
        s.first.get_or_insert(t);
        s.last = Some(t);
    }

    /// A message came that did not decode.
    pub fn refused(&self) {
        self.0.lock().expect("meter lock").malformed += 1;
    }

    pub fn malformed(&self) -> u64 {
        self.0.lock().expect("meter lock").malformed
    }

    pub fn count(&self) -> u64 {
        self.0.lock().expect("meter lock").count
    }

    /// How long nothing has come at `now`: since the last message, or since `since` if none came
    /// after it.
    pub fn silent_for(&self, since: Instant, now: Instant) -> Duration {
        let last = self.0.lock().expect("meter lock").last;
        now.saturating_duration_since(last.map_or(since, |l| l.max(since)))
    }

    /// Messages per second between the first and the last (None before two have come).
    pub fn rate_hz(&self) -> Option<f64> {
        let s = *self.0.lock().expect("meter lock");
        let span = s.last?.saturating_duration_since(s.first?).as_secs_f64();
        (s.count >= 2 && span > 0.0).then(|| (s.count - 1) as f64 / span)
    }

    /// One line on the stream against what the graph file declares for `task`; None before two
    /// messages.
    pub fn report(&self, task: &str, declared_hz: f64) -> Option<String> {
        let hz = self.rate_hz()?;
        let slow = if hz < declared_hz / 2.0 {
            ", below half its declared rate"
        } else {
            ""
        };
        let malformed = match self.malformed() {
            0 => String::new(),
            n => format!("; {n} malformed, dropped"),
        };
        Some(format!(
            "health: {task}: {} messages at {hz:.1} Hz (graph file: {declared_hz} Hz){slow}{malformed}",
            self.count()
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rate_and_silence_from_the_messages_seen() {
        let m = InputMeter::default();
        let t0 = Instant::now();
        assert_eq!(m.rate_hz(), None);
        assert_eq!(
            m.silent_for(t0, t0 + Duration::from_millis(300)),
            Duration::from_millis(300)
        );
        // Eleven messages 50 ms apart: 20 Hz over 0.5 s.
        for k in 0..11 {
            m.saw_at(t0 + Duration::from_millis(50 * k));
        }
        assert!((m.rate_hz().unwrap() - 20.0).abs() < 1e-9);
        let last = t0 + Duration::from_millis(500);
        assert_eq!(
            m.silent_for(t0, last + Duration::from_millis(1200)),
            Duration::from_millis(1200)
        );
        // Silence counts from `since` when the last message is older.
        assert_eq!(
            m.silent_for(last + Duration::from_secs(1), last + Duration::from_secs(3)),
            Duration::from_secs(2)
        );
        assert_eq!(
            m.report("camera", 20.0).unwrap(),
            "health: camera: 11 messages at 20.0 Hz (graph file: 20 Hz)"
        );
        // Malformed ones are said, and are not the stream being heard.
        m.refused();
        m.refused();
        assert_eq!(
            m.report("camera", 20.0).unwrap(),
            "health: camera: 11 messages at 20.0 Hz (graph file: 20 Hz); 2 malformed, dropped"
        );
        assert_eq!(m.count(), 11);
        assert!(m
            .report("joints", 100.0)
            .unwrap()
            .ends_with("below half its declared rate; 2 malformed, dropped"));
    }
}

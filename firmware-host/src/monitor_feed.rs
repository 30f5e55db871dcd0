//! The appliance's monitoring stream as a client that may join late sees it. Every event goes out
//! with its episode and index in the sample's attachment, and while an episode runs the appliance
//! answers a query on `invigorate/monitor/**` with every event of it so far. A client started before
//! the appliance (or connected mid-episode) therefore shows the episode from its first event, and
//! nothing twice.

use std::collections::{HashMap, HashSet, VecDeque};
use std::time::Duration;

use invigorate_transport::keys;

/// (episode, index) of one event: the episode a wall-clock id chosen when it starts, the index
/// counting from 1.
pub fn attachment(episode: u64, index: u64) -> Vec<u8> {
    let mut a = episode.to_le_bytes().to_vec();
    a.extend(index.to_le_bytes());
    a
}

fn parse_attachment(a: Option<&zenoh::bytes::ZBytes>) -> Option<(u64, u64)> {
    let b = a?.to_bytes();
    let (e, i) = (b.get(..8)?, b.get(8..16)?);
    Some((
        u64::from_le_bytes(e.try_into().ok()?),
        u64::from_le_bytes(i.try_into().ok()?),
    ))
}

/// One monitoring event: its kind (the key's last chunk) and its JSON payload.
pub struct FeedEvent {
    pub kind: String,
    pub payload: Vec<u8>,
}

pub struct MonitorFeed {
    session: zenoh::Session,
    live: zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>,
    /// The highest index shown, per episode.
    shown: HashMap<u64, u64>,
    /// Episodes whose history has been fetched.
    caught_up: HashSet<u64>,
    queue: VecDeque<FeedEvent>,
}

impl MonitorFeed {
    pub async fn open(session: zenoh::Session) -> anyhow::Result<Self> {
        let live = session
            .declare_subscriber(format!("{}/**", keys::MONITOR_PREFIX))
            .await
            .map_err(|e| anyhow::anyhow!("subscribing to the monitor stream: {e}"))?;
        Ok(MonitorFeed {
            session,
            live,
            shown: HashMap::new(),
            caught_up: HashSet::new(),
            queue: VecDeque::new(),
        })
    }

    fn kind_of(key: &str) -> String {
        key.trim_start_matches(keys::MONITOR_PREFIX)
            .trim_start_matches('/')
            .to_string()
    }

    /// Takes an event unless it was shown already.
    fn take(&mut self, at: Option<(u64, u64)>, key: &str, payload: Vec<u8>) {
        if let Some((episode, index)) = at {
            let last = self.shown.entry(episode).or_default();
            if index <= *last {
                return;
            }
            *last = index;
        }
        self.queue.push_back(FeedEvent {
            kind: Self::kind_of(key),
            payload,
        });
    }

    /// Asks the appliance for its episode's events so far; they are queued in order, after what
    /// was shown of that episode.
    async fn catch_up(&mut self) {
        let Ok(replies) = self
            .session
            .get(format!("{}/**", keys::MONITOR_PREFIX))
            .consolidation(zenoh::query::ConsolidationMode::None)
            .timeout(Duration::from_secs(1))
            .await
        else {
            return;
        };
        let mut got = vec![];
        while let Ok(r) = replies.recv_async().await {
            if let Ok(s) = r.result() {
                if let Some(at) = parse_attachment(s.attachment()) {
                    got.push((
                        at,
                        s.key_expr().as_str().to_string(),
                        s.payload().to_bytes().to_vec(),
                    ));
                }
            }
        }
        got.sort_by_key(|g| g.0);
        for (at, key, payload) in got {
            self.caught_up.insert(at.0);
            self.take(Some(at), &key, payload);
        }
    }

    /// The next event: a missed one first, else the next live one. None when the session ends.
    pub async fn next(&mut self) -> Option<FeedEvent> {
        loop {
            if let Some(e) = self.queue.pop_front() {
                return Some(e);
            }
            tokio::select! {
                s = self.live.recv_async() => {
                    let s = s.ok()?;
                    let at = parse_attachment(s.attachment());
                    // First word of an episode: what it said before we heard it comes first.
                    if let Some((episode, _)) = at {
                        if self.caught_up.insert(episode) {
                            self.catch_up().await;
                        }
                    }
                    let key = s.key_expr().as_str().to_string();
                    self.take(at, &key, s.payload().to_bytes().to_vec());
                }
                // Quiet: an episode may be running that we have not heard live yet.
                _ = tokio::time::sleep(Duration::from_millis(250)) => self.catch_up().await,
            }
        }
    }
}

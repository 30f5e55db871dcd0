//! Monitors that keep joining and leaving (the load `invigorate latency --monitors N` puts on the
//! appliance): each opens a Zenoh session to the appliance, follows the monitoring stream (its
//! history query included) for half a second to two, closes the session, and comes back.

use std::time::Duration;

use rand::{Rng, SeedableRng};
use tokio::sync::watch;

use invigorate_transport::ZenohSettings;

pub struct Crowd {
    stop: watch::Sender<bool>,
    tasks: Vec<tokio::task::JoinHandle<(usize, usize)>>,
}

impl Crowd {
    /// `n` monitors of the appliance at `endpoint` ("tcp/127.0.0.1:7490").
    pub fn start(n: usize, endpoint: &str) -> Self {
        let (stop, stopped) = watch::channel(false);
        let tasks = (0..n)
            .map(|i| {
                let endpoint = endpoint.to_string();
                let mut stopped = stopped.clone();
                tokio::spawn(async move {
                    let mut rng = rand::rngs::StdRng::seed_from_u64(i as u64);
                    let (mut joins, mut events) = (0, 0);
                    while !*stopped.borrow() {
                        let Ok(s) = ZenohSettings::peer_connecting_to(&endpoint).open().await
                        else {
                            tokio::time::sleep(Duration::from_millis(200)).await;
                            continue;
                        };
                        joins += 1;
                        if let Ok(mut feed) =
                            crate::monitor_feed::MonitorFeed::open(s.clone()).await
                        {
                            let stay =
                                tokio::time::sleep(Duration::from_millis(rng.gen_range(500..2000)));
                            tokio::pin!(stay);
                            loop {
                                tokio::select! {
                                    _ = &mut stay => break,
                                    _ = stopped.changed() => break,
                                    e = feed.next() => match e {
                                        Some(_) => events += 1,
                                        None => break,
                                    },
                                }
                            }
                        }
                        let _ = s.close().await;
                    }
                    (joins, events)
                })
            })
            .collect();
        Crowd { stop, tasks }
    }

    /// Stops every monitor: how many times they joined, and the events they received.
    pub async fn stop(self) -> (usize, usize) {
        let _ = self.stop.send(true);
        let mut total = (0, 0);
        for t in self.tasks {
            if let Ok((j, e)) = t.await {
                total = (total.0 + j, total.1 + e);
            }
        }
        total
    }
}

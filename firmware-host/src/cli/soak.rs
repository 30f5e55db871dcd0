//! `invigorate soak --minutes N`: the appliance on the real photos for a long run, the head camera at
//! 30 Hz, the real detector and G-Net: episodes back to back (each photo in turn, every motion
//! accepted, every question answered "no"), the process's resident memory sampled every 10 s. Prints
//! RSS over time, its least-squares slope after the first `--settle-minutes` (allocator and caches
//! warming up), and frame in -> action out per planning step (median, p99), first half against second.

use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant};

use invigorate::appliance::camera_run::CameraRun;
use invigorate::appliance::StepTiming;
use invigorate::standin::photo_robot::PhotoRobot;
use tokio::sync::mpsc;

#[derive(clap::Args)]
pub struct SoakArgs {
    #[arg(long, default_value_t = 20.0)]
    minutes: f64,
    /// The first minutes are left out of the slope.
    #[arg(long, default_value_t = 2.0)]
    settle_minutes: f64,
    /// The head camera's period (33 ms: 30 Hz).
    #[arg(long, default_value_t = 33)]
    camera_ms: u64,
    #[arg(long, default_value_t = 7491)]
    port: u16,
    #[command(flatten)]
    photo: super::latency::PhotoArgs,
    /// Each episode's log (overwritten by the next).
    #[arg(long, default_value = "out/soak/episode.mcap")]
    log: PathBuf,
}

/// Resident memory now (VmRSS), MB.
fn rss_mb() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with("VmRSS:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}

/// Least-squares slope of y over x.
pub fn slope(points: &[(f64, f64)]) -> Option<f64> {
    let n = points.len() as f64;
    if points.len() < 2 {
        return None;
    }
    let (mx, my) = points
        .iter()
        .fold((0.0, 0.0), |(a, b), (x, y)| (a + x / n, b + y / n));
    let sxx: f64 = points.iter().map(|(x, _)| (x - mx).powi(2)).sum();
    let sxy: f64 = points.iter().map(|(x, y)| (x - mx) * (y - my)).sum();
    (sxx > 0.0).then(|| sxy / sxx)
}

use super::latency::{percentile, total_ms};

pub async fn run(a: SoakArgs) -> anyhow::Result<()> {
    anyhow::ensure!(a.minutes > 0.0, "--minutes: more than 0");
    anyhow::ensure!(a.camera_ms >= 1, "--camera-ms: at least 1");
    let detector = a.photo.detector()?;
    let grounding = Some(a.photo.grounding()?);
    let photos = a.photo.photos()?;
    let (config, session) = super::latency::loopback_appliance(a.port).await?;
    let ns = config.zenoh.bridge_namespace.clone();
    let t0 = Instant::now();
    let end = t0 + Duration::from_secs_f64(a.minutes * 60.0);
    let samples = Arc::new(std::sync::Mutex::new(vec![(0.0, rss_mb().unwrap_or(0.0))]));
    let sampler = {
        let samples = samples.clone();
        tokio::spawn(async move {
            let mut tick = tokio::time::interval(Duration::from_secs(10));
            tick.tick().await;
            loop {
                tick.tick().await;
                if let Some(mb) = rss_mb() {
                    let at = t0.elapsed().as_secs_f64() / 60.0;
                    samples.lock().expect("samples lock").push((at, mb));
                }
            }
        })
    };
    let (tx, mut rx) = mpsc::unbounded_channel::<StepTiming>();
    let mut steps: Vec<(f64, StepTiming)> = vec![];
    let (mut episodes, mut failed) = (0usize, vec![]);
    while Instant::now() < end {
        let (photo, expression) = &photos[episodes % photos.len()];
        let mut robot = PhotoRobot::new(photo.clone(), Some(vec![]));
        robot.open_reply = Some(expression.clone());
        robot.camera.period = Duration::from_millis(a.camera_ms);
        let (robot, stop, task) = robot.spawn(a.port, ns.clone()).await?;
        let mut run = CameraRun::new(config.clone(), detector.clone(), expression, a.log.clone());
        run.seed = episodes as u64;
        run.grounding = grounding.clone();
        run.probe = Some(tx.clone());
        if let Err(e) = run.run(session.clone()).await {
            failed.push(format!("\"{expression}\": {e:#}"));
        }
        let _ = stop.send(true);
        let _ = task.await;
        let _ = robot.close().await;
        episodes += 1;
        while let Ok(t) = rx.try_recv() {
            steps.push((t0.elapsed().as_secs_f64() / 60.0, t));
        }
        anyhow::ensure!(
            failed.len() <= photos.len() || failed.len() * 2 <= episodes,
            "most episodes failed: {}",
            failed.join("; ")
        );
    }
    sampler.abort();
    let _ = session.close().await;
    let samples = samples.lock().expect("samples lock").clone();
    println!(
        "soak: {:.1} minutes, {episodes} episodes on {} real photos, {} planning steps, camera every {} ms",
        t0.elapsed().as_secs_f64() / 60.0,
        photos.len(),
        steps.len(),
        a.camera_ms
    );
    println!("\n| minute | RSS (MB) |\n|---:|---:|");
    let mut next = 0.0;
    for (at, mb) in &samples {
        if *at >= next {
            println!("| {at:.1} | {mb:.1} |");
            next = at.floor() + 1.0;
        }
    }
    let settled: Vec<(f64, f64)> = samples
        .iter()
        .copied()
        .filter(|(at, _)| *at >= a.settle_minutes)
        .collect();
    match slope(&settled) {
        Some(s) => println!(
            "\nRSS slope after minute {:.0}: {:+.2} MB per 10 minutes ({} samples, {:.1} -> {:.1} MB)",
            a.settle_minutes,
            s * 10.0,
            settled.len(),
            settled.first().map_or(0.0, |p| p.1),
            settled.last().map_or(0.0, |p| p.1)
        ),
        None => println!("\nRSS slope: too few samples after minute {:.0}", a.settle_minutes),
    }
    if !steps.is_empty() {
        let half = a.minutes / 2.0;
        println!("\n| frame in -> action out (ms) | steps | median | p99 |\n|---|---:|---:|---:|");
        for (name, part) in [
            ("whole run", steps.iter().collect::<Vec<_>>()),
            ("first half", steps.iter().filter(|s| s.0 < half).collect()),
            (
                "second half",
                steps.iter().filter(|s| s.0 >= half).collect(),
            ),
        ] {
            if part.is_empty() {
                continue;
            }
            let v: Vec<f64> = part.iter().map(|s| total_ms(&s.1)).collect();
            println!(
                "| {name} | {} | {:.1} | {:.1} |",
                v.len(),
                percentile(&v, 0.5),
                percentile(&v, 0.99)
            );
        }
    }
    for f in &failed {
        println!("refused or failed: {f}");
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_slope_is_least_squares() {
        // numpy.polyfit(x, y, 1) on these points: slope 1.8, intercept 1.3.
        let p = [(0.0, 1.5), (1.0, 2.5), (2.0, 5.5), (3.0, 6.5)];
        let s = super::slope(&p).unwrap();
        assert!((s - 1.8).abs() < 1e-12, "{s}");
        assert_eq!(super::slope(&[(1.0, 1.0)]), None);
        assert_eq!(super::slope(&[(1.0, 1.0), (1.0, 2.0)]), None);
    }
}

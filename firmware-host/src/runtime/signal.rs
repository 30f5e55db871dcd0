//! SIGINT and SIGTERM, as the runtime hears them: the first stops the robot and closes the episode
//! log; a second (Ctrl-C again while that takes its time) exits at once.

/// A receiver that turns true on SIGINT or SIGTERM: the episode stops the robot and closes its log.
/// A second signal ends the process with status 130, the log possibly incomplete.
pub fn shutdown_on_signal() -> tokio::sync::watch::Receiver<bool> {
    shutdown_on_signal_then(|| std::process::exit(130))
}

/// As `shutdown_on_signal`, with `force` run at the second signal instead of the exit.
pub fn shutdown_on_signal_then(
    force: impl FnOnce() + Send + 'static,
) -> tokio::sync::watch::Receiver<bool> {
    let (stop_tx, stop_rx) = tokio::sync::watch::channel(false);
    tokio::spawn(async move {
        let mut term = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate())
            .expect("SIGTERM handler");
        let mut int = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::interrupt())
            .expect("SIGINT handler");
        tokio::select! {
            _ = int.recv() => {}
            _ = term.recv() => {}
        }
        eprintln!(
            "shutting down: stopping the robot and closing the episode log (again to exit at once)"
        );
        let _ = stop_tx.send(true);
        tokio::select! {
            _ = int.recv() => {}
            _ = term.recv() => {}
        }
        eprintln!("second signal: exiting now; the episode log may be incomplete");
        force();
    });
    stop_rx
}

//! SIGINT and SIGTERM, as the runtime hears them.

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

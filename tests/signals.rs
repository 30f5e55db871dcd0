//! Signals, in a process of their own (a signal sent before a handler is installed would end the
//! test process): the first SIGINT or SIGTERM asks for a clean shutdown, a second one forces the
//! exit at once instead of being swallowed.

use std::time::Duration;

fn signal(name: &str) {
    let s = std::process::Command::new("kill")
        .args([&format!("-{name}"), &std::process::id().to_string()])
        .status()
        .unwrap();
    assert!(s.success());
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_second_signal_forces_the_exit_the_first_only_asks_for_a_clean_stop() {
    let (forced_tx, forced_rx) = std::sync::mpsc::channel();
    let mut stop = invigorate::runtime::signal::shutdown_on_signal_then(move || {
        let _ = forced_tx.send(());
    });
    // The handlers are installed by the spawned task.
    tokio::time::sleep(Duration::from_millis(300)).await;
    signal("INT");
    tokio::time::timeout(Duration::from_secs(5), stop.wait_for(|s| *s))
        .await
        .expect("the first signal asks for the shutdown")
        .unwrap();
    tokio::time::sleep(Duration::from_millis(300)).await;
    assert!(forced_rx.try_recv().is_err(), "forced at the first signal");
    signal("TERM");
    forced_rx
        .recv_timeout(Duration::from_secs(5))
        .expect("the second signal forces the exit");
}

//! Ctrl-C (SIGINT) and SIGTERM: every temporary file in flight (`lacquer_schema::inflight`:
//! a frame's `.frame_NNNN.exr.PID.tmp`, the pipeline cache's, an output folder's `.new`) is
//! removed, the USD bridge's process group is killed and its temporary folder removed, then
//! the process exits 128 + the signal (130, 143), as a shell reports a process killed by it.
//! Without this, exit would leave partial files and a Python child finishing its request.

/// Installs the handler (a thread waiting for the signals, not code in signal context).
#[cfg(unix)]
pub fn install() {
    use signal_hook::consts::{SIGINT, SIGTERM};
    let Ok(mut signals) = signal_hook::iterator::Signals::new([SIGINT, SIGTERM]) else {
        eprintln!("warning: cannot install the Ctrl-C handler; an interrupted run may leave temporary files and its USD bridge behind");
        return;
    };
    let _ = std::thread::Builder::new().name("lacquer-signals".into()).spawn(move || {
        if let Some(signal) = signals.forever().next() {
            lacquer_schema::inflight::remove_all();
            lacquer_importer::usd::shutdown();
            std::process::exit(128 + signal);
        }
    });
}

/// Elsewhere the bridge is still shut down on every exit path of `main`.
#[cfg(not(unix))]
pub fn install() {}

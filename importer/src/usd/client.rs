//! The bridge process: Python discovery, the versioned handshake, length-prefixed frames,
//! a timeout on every request (a reader thread and `recv_timeout`), and the child killed on
//! timeout, on a broken frame and on drop.

use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, Command, Stdio};
use std::sync::mpsc::{Receiver, RecvTimeoutError};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use serde_json::Value;

/// The bridge's source, shipped inside the binary.
pub const BRIDGE_SOURCE: &str = include_str!("../../usd_bridge/lacquer_usd_bridge.py");
/// The frame protocol both sides speak; a bridge saying another is refused.
pub const PROTOCOL: u64 = 1;
/// The usd-core release the README's commands install.
pub const USD_CORE_VERSION: &str = "26.11";
/// What installs usd-core into the project's venv.
pub const INSTALL_COMMAND: &str = "scripts/setup (or: python3 -m venv .venv && .venv/bin/pip install usd-core==26.11)";

/// Codeless schema of the layered model (schemas/usd/), registered in the bridge through
/// PXR_PLUGINPATH_NAME from a temporary copy, so the binary needs no source tree.
const SCHEMA_PLUGINFO: &str = include_str!("../../../schemas/usd/plugInfo.json");
const SCHEMA_GENERATED: &str = include_str!("../../../schemas/usd/generatedSchema.usda");
const SCHEMA_SOURCE: &str = include_str!("../../../schemas/usd/schema.usda");

/// Why the bridge could not serve a request.
#[derive(Debug)]
pub enum BridgeFailure {
    /// No Python, or a Python without usd-core: the message says what to install.
    ToolMissing(String),
    /// The bridge died, broke the protocol or timed out.
    Bridge(String),
    /// The bridge answered with an error about the stage (kind, message).
    Stage { kind: String, message: String },
}

/// A virtual environment's interpreter.
fn venv_python(venv: &Path) -> PathBuf {
    if cfg!(windows) {
        venv.join("Scripts").join("python.exe")
    } else {
        venv.join("bin").join("python")
    }
}

/// The nearest `.venv` with an interpreter in `start` or a folder above it.
fn venv_above(start: &Path) -> Option<PathBuf> {
    start.ancestors().map(|d| venv_python(&d.join(".venv"))).find(|p| p.is_file())
}

/// Which Python runs the bridge, found at run time: `LACQUER_PYTHON` (an interpreter),
/// else `LACQUER_VENV` (a virtual environment), else the nearest `.venv` in the folder of
/// the running executable or one above it (the repository's, for `target/*/lacquer`),
/// else `python3` on PATH.
pub fn python_candidates() -> Vec<PathBuf> {
    if let Some(p) = std::env::var_os("LACQUER_PYTHON") {
        return vec![PathBuf::from(p)];
    }
    if let Some(v) = std::env::var_os("LACQUER_VENV") {
        return vec![venv_python(Path::new(&v))];
    }
    let exe = std::env::current_exe().ok();
    let mut out: Vec<PathBuf> = exe.as_deref().and_then(Path::parent).and_then(venv_above).into_iter().collect();
    out.push(PathBuf::from(if cfg!(windows) { "python" } else { "python3" }));
    out
}

struct Frame(Result<Vec<u8>, String>);

/// A response's binary part: the arrays, in the frame they came in.
pub struct Blob {
    frame: Vec<u8>,
    start: usize,
}

impl std::fmt::Debug for Blob {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Blob({} bytes)", self.frame.len() - self.start)
    }
}

impl Blob {
    pub fn bytes(&self) -> &[u8] {
        &self.frame[self.start..]
    }
}

pub struct Bridge {
    child: Child,
    stdin: ChildStdin,
    frames: Receiver<Frame>,
    stderr: Arc<Mutex<Vec<u8>>>,
    pub python: PathBuf,
    pub usd_version: String,
    _schema_dir: Option<tempfile_dir::TempDir>,
}

/// A tiny temporary-directory holder (no extra dependency).
mod tempfile_dir {
    use std::path::PathBuf;
    pub struct TempDir(pub PathBuf);
    impl Drop for TempDir {
        fn drop(&mut self) {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
    pub fn create() -> Option<TempDir> {
        use std::sync::atomic::{AtomicU64, Ordering};
        static N: AtomicU64 = AtomicU64::new(0);
        let dir = std::env::temp_dir().join(format!(
            "lacquer-usd-schema-{}-{}",
            std::process::id(),
            N.fetch_add(1, Ordering::Relaxed)
        ));
        std::fs::create_dir_all(&dir).ok()?;
        Some(TempDir(dir))
    }
}

fn read_frame(r: &mut impl Read) -> Result<Vec<u8>, String> {
    let mut len = [0u8; 4];
    r.read_exact(&mut len).map_err(|e| format!("the bridge closed its output ({e})"))?;
    let n = u32::from_le_bytes(len) as usize;
    let mut buf = Vec::new();
    buf.try_reserve_exact(n).map_err(|_| format!("frame of {n} bytes does not fit in memory"))?;
    buf.resize(n, 0);
    r.read_exact(&mut buf).map_err(|e| format!("the bridge's frame of {n} bytes was cut short ({e})"))?;
    Ok(buf)
}

impl Bridge {
    /// Starts the bridge with the first Python that runs; `timeout` bounds the handshake.
    pub fn start(timeout: Duration) -> Result<Bridge, BridgeFailure> {
        let mut tried = Vec::new();
        for python in python_candidates() {
            match Self::start_with(&python, timeout) {
                Ok(b) => return Ok(b),
                Err(StartError::NotFound(e)) => tried.push(format!("{} ({e})", python.display())),
                Err(StartError::Failure(f)) => return Err(f),
            }
        }
        Err(BridgeFailure::ToolMissing(format!(
            "no Python to run the USD bridge (tried {}); install Python 3 and usd-core {USD_CORE_VERSION}: {INSTALL_COMMAND}, or set LACQUER_PYTHON (an interpreter) or LACQUER_VENV (a virtual environment)",
            tried.join(", ")
        )))
    }

    fn start_with(python: &Path, timeout: Duration) -> Result<Bridge, StartError> {
        let schema_dir = tempfile_dir::create();
        let mut cmd = Command::new(python);
        cmd.arg("-u").arg("-c").arg(BRIDGE_SOURCE);
        if let Some(dir) = &schema_dir {
            let ok = std::fs::write(dir.0.join("plugInfo.json"), SCHEMA_PLUGINFO).is_ok()
                && std::fs::write(dir.0.join("generatedSchema.usda"), SCHEMA_GENERATED).is_ok()
                && std::fs::write(dir.0.join("schema.usda"), SCHEMA_SOURCE).is_ok();
            if ok {
                // The platform's list separator (`:`, or `;` on Windows), as USD reads it.
                let existing = std::env::var_os("PXR_PLUGINPATH_NAME");
                let paths = std::iter::once(dir.0.clone()).chain(existing.iter().flat_map(std::env::split_paths));
                if let Ok(paths) = std::env::join_paths(paths) {
                    cmd.env("PXR_PLUGINPATH_NAME", paths);
                }
            }
        }
        cmd.stdin(Stdio::piped()).stdout(Stdio::piped()).stderr(Stdio::piped());
        let mut child = cmd.spawn().map_err(StartError::NotFound)?;
        let stdin = child.stdin.take().expect("piped stdin");
        let mut stdout = child.stdout.take().expect("piped stdout");
        let mut stderr_pipe = child.stderr.take().expect("piped stderr");
        let stderr = Arc::new(Mutex::new(Vec::new()));
        {
            let stderr = Arc::clone(&stderr);
            std::thread::spawn(move || {
                let mut buf = [0u8; 8192];
                while let Ok(n) = stderr_pipe.read(&mut buf) {
                    if n == 0 {
                        break;
                    }
                    let mut s = stderr.lock().unwrap_or_else(|p| p.into_inner());
                    s.extend_from_slice(&buf[..n]);
                    // Keep the last 64 KiB: USD can be chatty.
                    if s.len() > 65536 {
                        let cut = s.len() - 65536;
                        s.drain(..cut);
                    }
                }
            });
        }
        let (tx, frames) = std::sync::mpsc::sync_channel::<Frame>(1);
        std::thread::spawn(move || loop {
            let f = read_frame(&mut stdout);
            let end = f.is_err();
            if tx.send(Frame(f)).is_err() || end {
                break;
            }
        });
        let mut bridge = Bridge {
            child,
            stdin,
            frames,
            stderr,
            python: python.to_path_buf(),
            usd_version: String::new(),
            _schema_dir: schema_dir,
        };
        let hello = bridge.receive(timeout, "the handshake").map_err(StartError::Failure)?;
        let hello: Value = serde_json::from_slice(&hello)
            .map_err(|e| StartError::Failure(BridgeFailure::Bridge(format!("the bridge's hello is not JSON: {e}"))))?;
        if hello.get("bridge").and_then(Value::as_str) != Some("lacquer-usd") {
            return Err(StartError::Failure(BridgeFailure::Bridge(format!("unexpected hello from the bridge: {hello}"))));
        }
        let protocol = hello.get("protocol").and_then(Value::as_u64).unwrap_or(0);
        if protocol != PROTOCOL {
            return Err(StartError::Failure(BridgeFailure::Bridge(format!(
                "the USD bridge speaks protocol {protocol}, this lacquer speaks {PROTOCOL}"
            ))));
        }
        if hello.get("error").and_then(Value::as_str) == Some("no-pxr") {
            let msg = hello.get("message").and_then(Value::as_str).unwrap_or("");
            return Err(StartError::Failure(BridgeFailure::ToolMissing(format!(
                "{} cannot import pxr ({msg}): usd-core {USD_CORE_VERSION} is not installed; install it with {INSTALL_COMMAND}, or point LACQUER_PYTHON at a Python that has it",
                python.display()
            ))));
        }
        bridge.usd_version = hello.get("usd").and_then(Value::as_str).unwrap_or("?").to_string();
        Ok(bridge)
    }

    fn stderr_tail(&self) -> String {
        // Give the stderr thread a moment to catch the last words of a dying child.
        std::thread::sleep(Duration::from_millis(50));
        let s = self.stderr.lock().unwrap_or_else(|p| p.into_inner());
        let text = String::from_utf8_lossy(&s);
        let lines: Vec<&str> = text.lines().filter(|l| !l.trim().is_empty()).collect();
        let tail = lines[lines.len().saturating_sub(6)..].join("\n");
        if tail.is_empty() {
            String::new()
        } else {
            format!("; its stderr ends with:\n{tail}")
        }
    }

    fn fail(&mut self, what: String) -> BridgeFailure {
        let _ = self.child.kill();
        let status = self.child.wait().ok();
        let status = status.map_or(String::new(), |s| format!(" (exit status: {s})"));
        BridgeFailure::Bridge(format!("{what}{status}{}", self.stderr_tail()))
    }

    fn receive(&mut self, timeout: Duration, what: &str) -> Result<Vec<u8>, BridgeFailure> {
        match self.frames.recv_timeout(timeout) {
            Ok(Frame(Ok(bytes))) => Ok(bytes),
            Ok(Frame(Err(e))) => Err(self.fail(format!("the USD bridge failed during {what}: {e}"))),
            Err(RecvTimeoutError::Timeout) => Err(self
                .fail(format!("the USD bridge did not answer {what} within {:.1} s; it was killed", timeout.as_secs_f64()))),
            Err(RecvTimeoutError::Disconnected) => Err(self.fail(format!("the USD bridge is gone ({what})"))),
        }
    }

    /// Sends one request and waits at most `timeout` for its response: the header JSON
    /// and the blob its arrays live in.
    pub fn request(&mut self, req: &Value, timeout: Duration) -> Result<(Value, Blob), BridgeFailure> {
        let body = serde_json::to_vec(req).expect("request serialises");
        let mut frame = (body.len() as u32).to_le_bytes().to_vec();
        frame.extend_from_slice(&body);
        if let Err(e) = self.stdin.write_all(&frame).and_then(|_| self.stdin.flush()) {
            return Err(self.fail(format!("cannot write to the USD bridge: {e}")));
        }
        let bytes = self.receive(timeout, "a request")?;
        if bytes.len() < 4 {
            return Err(self.fail("the USD bridge sent a response without a header".into()));
        }
        let hlen = u32::from_le_bytes([bytes[0], bytes[1], bytes[2], bytes[3]]) as usize;
        if 4 + hlen > bytes.len() {
            return Err(self.fail(format!("the USD bridge's header length {hlen} exceeds its frame")));
        }
        let header: Value = match serde_json::from_slice(&bytes[4..4 + hlen]) {
            Ok(v) => v,
            Err(e) => return Err(self.fail(format!("the USD bridge's header is not JSON: {e}"))),
        };
        if let Some(err) = header.get("error") {
            let kind = err.get("kind").and_then(Value::as_str).unwrap_or("bridge").to_string();
            let message = err.get("message").and_then(Value::as_str).unwrap_or("").to_string();
            return Err(BridgeFailure::Stage { kind, message });
        }
        // The blob stays where it is in the frame (no 26 MB memmove for a 1M-triangle mesh).
        Ok((header, Blob { frame: bytes, start: 4 + hlen }))
    }

    /// Whether the child is still running.
    pub fn alive(&mut self) -> bool {
        matches!(self.child.try_wait(), Ok(None))
    }

    /// The child's process id (tests kill it).
    pub fn pid(&self) -> u32 {
        self.child.id()
    }
}

impl Drop for Bridge {
    fn drop(&mut self) {
        let _ = self.stdin.write_all(&{
            let q = br#"{"op":"quit"}"#;
            let mut f = (q.len() as u32).to_le_bytes().to_vec();
            f.extend_from_slice(q);
            f
        });
        let _ = self.stdin.flush();
        // A short grace period, then kill: drop never waits on a hung bridge.
        for _ in 0..20 {
            if !matches!(self.child.try_wait(), Ok(None)) {
                return;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

enum StartError {
    NotFound(std::io::Error),
    Failure(BridgeFailure),
}

//! The bridge process: Python discovery; an isolated start (`python -I`, its source and the
//! schema plugin in a private temporary folder that is also its working directory, removed
//! once the handshake is done); the versioned handshake; frames with a magic word and a size
//! cap, checked before anything is allocated, on pipes of their own (fd 3 and 4 on unix, with
//! the child's fd 1 sent to its stderr); a timeout on the handshake and on every request; and
//! the child's whole process group killed on timeout, on a broken frame, on drop, from
//! [`kill_all`] (the CLI's Ctrl-C handler) and, on Linux, when this process dies
//! (`PR_SET_PDEATHSIG`).

use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc::{Receiver, RecvTimeoutError};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use serde_json::Value;

/// The bridge's source, shipped inside the binary.
pub const BRIDGE_SOURCE: &str = include_str!("../../usd_bridge/lacquer_usd_bridge.py");
/// The frame protocol both sides speak; a bridge saying another is refused.
pub const PROTOCOL: u64 = 2;
/// Every frame starts with these four bytes, then a little-endian u32 length.
pub const FRAME_MAGIC: [u8; 4] = *b"LQUB";
/// The largest frame either side accepts (2 GiB: a stage of some 80M triangles); a length
/// over it is a protocol error before a byte is allocated.
pub const MAX_FRAME_BYTES: usize = 2 << 30;
/// How long Python may take to start and import usd-core (`UsdOptions::handshake_timeout`).
pub const HANDSHAKE_TIMEOUT: Duration = Duration::from_secs(15);
/// `LACQUER_BRIDGE_TEST_OPS=1` in the environment enables the test-only requests (`sleep`,
/// `crash`) on both sides; without it the bridge answers them as unknown and this side
/// refuses to send them.
pub const TEST_OPS_ENV: &str = "LACQUER_BRIDGE_TEST_OPS";
/// With the test-only requests enabled, every import first sleeps this many seconds (a slow
/// stage for the interruption tests).
pub const TEST_IMPORT_SLEEP_ENV: &str = "LACQUER_BRIDGE_TEST_IMPORT_SLEEP";
/// The usd-core release the README's commands install.
pub const USD_CORE_VERSION: &str = "26.11";
/// What installs usd-core into the project's venv.
pub const INSTALL_COMMAND: &str = "scripts/setup (or: python3 -m venv .venv && .venv/bin/pip install usd-core==26.11)";

/// Codeless schema of the layered model (schemas/usd/), registered in the bridge through
/// PXR_PLUGINPATH_NAME from the temporary folder, so the binary needs no source tree.
const SCHEMA_PLUGINFO: &str = include_str!("../../../schemas/usd/plugInfo.json");
const SCHEMA_GENERATED: &str = include_str!("../../../schemas/usd/generatedSchema.usda");
const SCHEMA_SOURCE: &str = include_str!("../../../schemas/usd/schema.usda");

/// The most a frame's first read reserves; a longer frame grows as its bytes arrive, so a
/// length that lies costs no more than the bytes really sent.
const FIRST_RESERVE: usize = 64 << 20;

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

/// How a bridge starts.
#[derive(Clone, Debug)]
pub struct BridgeOptions {
    /// Python starting and importing usd-core, up to its hello.
    pub handshake_timeout: Duration,
    /// The largest frame accepted, both ways.
    pub max_frame_bytes: usize,
    /// The test-only requests (`sleep`, `crash`); default: [`TEST_OPS_ENV`] is `1`.
    pub test_ops: bool,
}

impl Default for BridgeOptions {
    fn default() -> Self {
        Self {
            handshake_timeout: HANDSHAKE_TIMEOUT,
            max_frame_bytes: MAX_FRAME_BYTES,
            test_ops: std::env::var_os(TEST_OPS_ENV).is_some_and(|v| v == "1"),
        }
    }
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

/// This side's ends of the protocol: where requests go, where responses come from.
type Requests = Box<dyn Write + Send>;
type Responses = Box<dyn Read + Send>;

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
    requests: Requests,
    frames: Receiver<Frame>,
    stderr: Arc<Mutex<Vec<u8>>>,
    max_frame_bytes: usize,
    test_ops: bool,
    pub python: PathBuf,
    pub usd_version: String,
    /// Whether usd-core registered the layered model's schema (schemas/usd/).
    pub schema_registered: bool,
    /// The private folder: until the handshake is done (usd-core has read the plugin by then).
    folder: Option<tempfile::TempDir>,
    /// The child has been reaped: its pid (and so its group id) may belong to another now.
    reaped: bool,
    _live: Live,
}

// ---------------------------------------------------------------------------------------
// Every bridge alive in this process, so that a signal handler can kill them and remove their
// folders without waiting for whoever holds a bridge.

struct LiveEntry {
    id: u64,
    pid: Option<u32>,
    folder: Option<PathBuf>,
}

static LIVE: Mutex<Vec<LiveEntry>> = Mutex::new(Vec::new());

fn live() -> std::sync::MutexGuard<'static, Vec<LiveEntry>> {
    LIVE.lock().unwrap_or_else(|p| p.into_inner())
}

/// One bridge's entry in [`LIVE`], removed on drop.
struct Live(u64);

impl Live {
    fn new(folder: &Path) -> Live {
        use std::sync::atomic::{AtomicU64, Ordering};
        static NEXT: AtomicU64 = AtomicU64::new(0);
        let id = NEXT.fetch_add(1, Ordering::Relaxed);
        live().push(LiveEntry { id, pid: None, folder: Some(folder.to_path_buf()) });
        Live(id)
    }

    fn update(&self, f: impl FnOnce(&mut LiveEntry)) {
        if let Some(e) = live().iter_mut().find(|e| e.id == self.0) {
            f(e);
        }
    }
}

impl Drop for Live {
    fn drop(&mut self) {
        live().retain(|e| e.id != self.0);
    }
}

/// Kills every bridge's process group and removes every bridge folder, without waiting for
/// anything: for a process about to exit on a signal. Bridges still held see their child
/// gone.
pub fn kill_all() {
    for e in std::mem::take(&mut *live()) {
        if let Some(pid) = e.pid {
            kill_group(pid);
        }
        if let Some(folder) = e.folder {
            let _ = std::fs::remove_dir_all(folder);
        }
    }
}

/// SIGKILL to the child's process group (it leads its own). Called before the child is
/// reaped, so the group id cannot have been reused.
#[cfg(unix)]
fn kill_group(pid: u32) {
    // SAFETY: kill has no memory effects; a group that is gone gives ESRCH.
    unsafe {
        libc::kill(-(pid as libc::pid_t), libc::SIGKILL);
    }
}

#[cfg(not(unix))]
fn kill_group(_pid: u32) {}

// ---------------------------------------------------------------------------------------
// Starting the child.

/// Spawns from one thread that lives as long as the process: Linux sends PR_SET_PDEATHSIG
/// when the *thread* that forked the child ends, so a child forked by a short-lived thread
/// (a test's, a worker's) would be killed while the process still uses it.
fn spawn(cmd: Command) -> std::io::Result<Child> {
    type Job = (Command, std::sync::mpsc::Sender<std::io::Result<Child>>);
    static SPAWNER: Mutex<Option<std::sync::mpsc::Sender<Job>>> = Mutex::new(None);
    let mut spawner = SPAWNER.lock().unwrap_or_else(|p| p.into_inner());
    if spawner.is_none() {
        let (tx, rx) = std::sync::mpsc::channel::<Job>();
        std::thread::Builder::new().name("lacquer-usd-spawner".into()).spawn(move || {
            for (mut cmd, reply) in rx {
                let _ = reply.send(cmd.spawn());
            }
        })?;
        *spawner = Some(tx);
    }
    let (reply, answer) = std::sync::mpsc::channel();
    let gone = || std::io::Error::other("the bridge's spawning thread is gone");
    spawner.as_ref().expect("started above").send((cmd, reply)).map_err(|_| gone())?;
    drop(spawner);
    answer.recv().map_err(|_| gone())?
}

/// The protocol's pipes on unix: requests on the child's fd 3, responses from its fd 4.
/// Returns this side's ends and the child's (to close once it is spawned).
#[cfg(unix)]
fn protocol_pipes(cmd: &mut Command) -> std::io::Result<(Requests, Responses, Vec<std::os::fd::OwnedFd>)> {
    use std::os::fd::{AsRawFd, OwnedFd};
    use std::os::unix::process::CommandExt;
    let (req_r, req_w) = std::io::pipe()?;
    let (resp_r, resp_w) = std::io::pipe()?;
    let (child_in, child_out) = (OwnedFd::from(req_r), OwnedFd::from(resp_w));
    let (a, b) = (child_in.as_raw_fd(), child_out.as_raw_fd());
    let parent = std::process::id() as libc::pid_t;
    // SAFETY: only async-signal-safe calls (fcntl, dup2, prctl, getppid, _exit) between
    // fork and exec.
    unsafe {
        cmd.pre_exec(move || {
            // Out of the way first (either may be 3 or 4), then onto 3 and 4: dup2 clears
            // close-on-exec on the copy.
            let (a2, b2) = (libc::fcntl(a, libc::F_DUPFD_CLOEXEC, 10), libc::fcntl(b, libc::F_DUPFD_CLOEXEC, 10));
            if a2 < 0 || b2 < 0 || libc::dup2(a2, 3) < 0 || libc::dup2(b2, 4) < 0 {
                return Err(std::io::Error::last_os_error());
            }
            #[cfg(target_os = "linux")]
            {
                // Killed with this process, even by SIGKILL; and if it died already, at once.
                if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL) != 0 {
                    return Err(std::io::Error::last_os_error());
                }
                if libc::getppid() != parent {
                    libc::_exit(1);
                }
            }
            #[cfg(not(target_os = "linux"))]
            let _ = parent;
            Ok(())
        });
    }
    // Its own process group: a terminal's Ctrl-C reaches Lacquer alone, and killing the
    // group takes anything the bridge started.
    cmd.process_group(0);
    cmd.arg("--fds").arg("3").arg("4");
    cmd.stdin(Stdio::null());
    Ok((
        Box::new(std::fs::File::from(OwnedFd::from(req_w))),
        Box::new(std::fs::File::from(OwnedFd::from(resp_r))),
        vec![child_in, child_out],
    ))
}

/// PYTHONPATH as the bridge gets it: empty entries (Python's "the working directory")
/// dropped, relative ones made absolute against this process's working directory.
fn bridge_pythonpath() -> Option<std::ffi::OsString> {
    let value = std::env::var_os("PYTHONPATH")?;
    let cwd = std::env::current_dir().ok();
    let entries: Vec<PathBuf> = std::env::split_paths(&value)
        .filter(|p| !p.as_os_str().is_empty())
        .filter_map(|p| if p.is_absolute() { Some(p) } else { cwd.as_ref().map(|c| c.join(p)) })
        .collect();
    std::env::join_paths(entries).ok()
}

fn read_frame(r: &mut impl Read, max: usize) -> Result<Vec<u8>, String> {
    let mut head = [0u8; 8];
    r.read_exact(&mut head).map_err(|e| format!("the bridge closed its output ({e})"))?;
    if head[..4] != FRAME_MAGIC {
        return Err(format!(
            "protocol error: a frame starts with {:02x?} ({:?}), not the magic word {:?}: something other than the bridge wrote to its protocol pipe",
            &head,
            String::from_utf8_lossy(&head),
            String::from_utf8_lossy(&FRAME_MAGIC)
        ));
    }
    let n = u32::from_le_bytes([head[4], head[5], head[6], head[7]]) as usize;
    if n > max {
        return Err(format!("protocol error: a frame claims {n} bytes, over the limit of {max}"));
    }
    let mut buf = Vec::new();
    buf.try_reserve_exact(n.min(FIRST_RESERVE)).map_err(|_| format!("a frame of {n} bytes does not fit in memory"))?;
    r.take(n as u64).read_to_end(&mut buf).map_err(|e| format!("the bridge's frame of {n} bytes was cut short ({e})"))?;
    if buf.len() < n {
        return Err(format!("the bridge's frame of {n} bytes was cut short after {} bytes", buf.len()));
    }
    Ok(buf)
}

fn frame(body: &[u8]) -> Vec<u8> {
    let mut f = Vec::with_capacity(8 + body.len());
    f.extend_from_slice(&FRAME_MAGIC);
    f.extend_from_slice(&(body.len() as u32).to_le_bytes());
    f.extend_from_slice(body);
    f
}

impl Bridge {
    /// Starts the bridge with the first Python that runs.
    pub fn start(opts: &BridgeOptions) -> Result<Bridge, BridgeFailure> {
        let mut tried = Vec::new();
        for python in python_candidates() {
            match Self::start_with(&python, opts) {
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

    fn start_with(python: &Path, opts: &BridgeOptions) -> Result<Bridge, StartError> {
        let failure = |what: &str, e: std::io::Error| {
            StartError::Failure(BridgeFailure::Bridge(format!(
                "cannot prepare the USD bridge's folder in {}: {what}: {e}",
                std::env::temp_dir().display()
            )))
        };
        // Unpredictable name, mode 0700: nobody else can plant or read anything in it.
        let mut builder = tempfile::Builder::new();
        builder.prefix("lacquer-usd-");
        #[cfg(unix)]
        builder.permissions(std::os::unix::fs::PermissionsExt::from_mode(0o700));
        let folder = builder.tempdir().map_err(|e| failure("creating it", e))?;
        let live = Live::new(folder.path());
        let dir = std::path::absolute(folder.path()).map_err(|e| failure("finding it", e))?;
        let script = dir.join("lacquer_usd_bridge.py");
        let schema = dir.join("schema");
        std::fs::write(&script, BRIDGE_SOURCE).map_err(|e| failure("writing the bridge", e))?;
        std::fs::create_dir(&schema)
            .and_then(|_| std::fs::write(schema.join("plugInfo.json"), SCHEMA_PLUGINFO))
            .and_then(|_| std::fs::write(schema.join("generatedSchema.usda"), SCHEMA_GENERATED))
            .and_then(|_| std::fs::write(schema.join("schema.usda"), SCHEMA_SOURCE))
            .map_err(|e| failure("writing the schema plugin", e))?;

        // -I: neither the working directory nor the script's nor the user's site-packages on
        // sys.path, PYTHON* variables ignored (the bridge puts PYTHONPATH back itself).
        let mut cmd = Command::new(python);
        cmd.arg("-I").arg(&script).current_dir(&dir);
        // The platform's list separator (`:`, or `;` on Windows), as USD reads it.
        let existing = std::env::var_os("PXR_PLUGINPATH_NAME");
        let paths = std::iter::once(schema.clone()).chain(existing.iter().flat_map(std::env::split_paths));
        let plugins =
            std::env::join_paths(paths).map_err(|e| failure("joining PXR_PLUGINPATH_NAME", std::io::Error::other(e)))?;
        cmd.env("PXR_PLUGINPATH_NAME", plugins);
        match bridge_pythonpath() {
            Some(p) => cmd.env("PYTHONPATH", p),
            None => cmd.env_remove("PYTHONPATH"),
        };
        if opts.test_ops {
            cmd.env(TEST_OPS_ENV, "1");
        } else {
            cmd.env_remove(TEST_OPS_ENV);
        }
        let (err_r, err_w) = std::io::pipe().map_err(StartError::NotFound)?;
        #[cfg(unix)]
        let (requests, mut responses, child_ends) = {
            let pipes = protocol_pipes(&mut cmd).map_err(StartError::NotFound)?;
            // fd 1 into the stderr pipe: nothing Python or usd-core prints reaches the protocol.
            cmd.stdout(err_w.try_clone().map_err(StartError::NotFound)?);
            pipes
        };
        #[cfg(not(unix))]
        {
            // No fd passing: the protocol on stdin / stdout, which the bridge moves off fd 1
            // (onto a private descriptor, fd 1 then pointing at stderr) before anything else.
            cmd.arg("--stdio").stdin(Stdio::piped()).stdout(Stdio::piped());
        }
        cmd.arg("--max-frame").arg(opts.max_frame_bytes.to_string());
        cmd.stderr(err_w);
        let child = spawn(cmd).map_err(StartError::NotFound)?;
        live.update(|e| e.pid = Some(child.id()));
        #[cfg(unix)]
        drop(child_ends);
        #[cfg(not(unix))]
        let mut child = child;
        #[cfg(not(unix))]
        let (requests, mut responses): (Requests, Responses) =
            (Box::new(child.stdin.take().expect("piped stdin")), Box::new(child.stdout.take().expect("piped stdout")));

        let stderr = Arc::new(Mutex::new(Vec::new()));
        {
            let stderr = Arc::clone(&stderr);
            let mut err_r = err_r;
            std::thread::spawn(move || {
                let mut buf = [0u8; 8192];
                while let Ok(n) = err_r.read(&mut buf) {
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
        let max = opts.max_frame_bytes;
        std::thread::spawn(move || loop {
            let f = read_frame(&mut responses, max);
            let end = f.is_err();
            if tx.send(Frame(f)).is_err() || end {
                break;
            }
        });
        let mut bridge = Bridge {
            child,
            requests,
            frames,
            stderr,
            max_frame_bytes: opts.max_frame_bytes,
            test_ops: opts.test_ops,
            python: python.to_path_buf(),
            usd_version: String::new(),
            schema_registered: false,
            folder: Some(folder),
            reaped: false,
            _live: live,
        };
        let hello = bridge
            .receive(
                opts.handshake_timeout,
                "the handshake (Python starting and importing usd-core)",
                "--usd-handshake-timeout",
            )
            .map_err(StartError::Failure)?;
        // usd-core has read the schema plugin and Python the script: the folder goes now, so
        // nothing (not even a SIGKILL of this process) can leave it behind.
        bridge.folder = None;
        bridge._live.update(|e| e.folder = None);
        let hello: Value = match serde_json::from_slice(&hello) {
            Ok(v) => v,
            Err(e) => {
                return Err(StartError::Failure(bridge.fail(format!("protocol error: the bridge's hello is not JSON: {e}"))))
            }
        };
        if hello.get("bridge").and_then(Value::as_str) != Some("lacquer-usd") {
            return Err(StartError::Failure(
                bridge.fail(format!("protocol error: unexpected hello from the bridge: {hello}")),
            ));
        }
        let protocol = hello.get("protocol").and_then(Value::as_u64).unwrap_or(0);
        if protocol != PROTOCOL {
            return Err(StartError::Failure(
                bridge.fail(format!("the USD bridge speaks protocol {protocol}, this lacquer speaks {PROTOCOL}")),
            ));
        }
        if hello.get("error").and_then(Value::as_str) == Some("no-pxr") {
            let msg = hello.get("message").and_then(Value::as_str).unwrap_or("");
            return Err(StartError::Failure(BridgeFailure::ToolMissing(format!(
                "{} cannot import pxr ({msg}): usd-core {USD_CORE_VERSION} is not installed; install it with {INSTALL_COMMAND}, or point LACQUER_PYTHON at a Python that has it",
                python.display()
            ))));
        }
        bridge.usd_version = hello.get("usd").and_then(Value::as_str).unwrap_or("?").to_string();
        bridge.schema_registered = hello.get("schema").and_then(Value::as_bool).unwrap_or(false);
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

    /// Kills the child's group (while the child is unreaped, so the id is still its group's)
    /// and reaps it.
    fn kill(&mut self) -> Option<std::process::ExitStatus> {
        if !self.reaped {
            kill_group(self.child.id());
        }
        let _ = self.child.kill();
        let status = self.child.wait().ok();
        self.mark_reaped();
        status
    }

    fn mark_reaped(&mut self) {
        self.reaped = true;
        self._live.update(|e| e.pid = None);
    }

    fn fail(&mut self, what: String) -> BridgeFailure {
        let status = self.kill().map_or(String::new(), |s| format!(" (exit status: {s})"));
        BridgeFailure::Bridge(format!("{what}{status}{}", self.stderr_tail()))
    }

    /// The next frame, within `timeout` (`flag` is the command line's name for it).
    fn receive(&mut self, timeout: Duration, what: &str, flag: &str) -> Result<Vec<u8>, BridgeFailure> {
        match self.frames.recv_timeout(timeout) {
            Ok(Frame(Ok(bytes))) => Ok(bytes),
            Ok(Frame(Err(e))) => Err(self.fail(format!("the USD bridge failed during {what}: {e}"))),
            Err(RecvTimeoutError::Timeout) => Err(self.fail(format!(
                "the USD bridge did not answer {what} within {:.1} s ({flag} sets the limit); it was killed",
                timeout.as_secs_f64()
            ))),
            Err(RecvTimeoutError::Disconnected) => Err(self.fail(format!("the USD bridge is gone ({what})"))),
        }
    }

    /// Sends one request and waits at most `timeout` for its response: the header JSON
    /// and the blob its arrays live in. Only `import`, `validate` and `validators` are sent unless the
    /// bridge was started with the test-only requests.
    pub fn request(&mut self, req: &Value, timeout: Duration) -> Result<(Value, Blob), BridgeFailure> {
        let op = req.get("op").and_then(Value::as_str).unwrap_or("");
        if !matches!(op, "import" | "validate" | "validators") && !self.test_ops {
            return Err(BridgeFailure::Bridge(format!("the request {op:?} is test-only ({TEST_OPS_ENV}=1 enables it)")));
        }
        let body = serde_json::to_vec(req).expect("request serialises");
        if body.len() > self.max_frame_bytes {
            return Err(BridgeFailure::Bridge(format!("a request of {} bytes is over the frame limit", body.len())));
        }
        if let Err(e) = self.requests.write_all(&frame(&body)).and_then(|_| self.requests.flush()) {
            return Err(self.fail(format!("cannot write to the USD bridge: {e}")));
        }
        let bytes = self.receive(timeout, "a request", "--usd-timeout")?;
        if bytes.len() < 4 {
            return Err(self.fail("protocol error: the USD bridge sent a response without a header".into()));
        }
        let hlen = u32::from_le_bytes([bytes[0], bytes[1], bytes[2], bytes[3]]) as usize;
        if 4 + hlen > bytes.len() {
            return Err(self.fail(format!("protocol error: the USD bridge's header length {hlen} exceeds its frame")));
        }
        let header: Value = match serde_json::from_slice(&bytes[4..4 + hlen]) {
            Ok(v) => v,
            Err(e) => return Err(self.fail(format!("protocol error: the USD bridge's header is not JSON: {e}"))),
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
        if matches!(self.child.try_wait(), Ok(None)) {
            return true;
        }
        self.mark_reaped();
        false
    }

    /// The child's process id (tests kill it).
    pub fn pid(&self) -> u32 {
        self.child.id()
    }
}

impl Drop for Bridge {
    fn drop(&mut self) {
        let _ = self.requests.write_all(&frame(br#"{"op":"quit"}"#));
        let _ = self.requests.flush();
        // A short grace period (without reaping it, so that its group id stays its own),
        // then the group is killed: drop never waits on a hung bridge.
        for _ in 0..20 {
            if self.reaped || exited(self.child.id()) {
                break;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        self.kill();
    }
}

/// Whether the child has exited, leaving it unreaped.
#[cfg(unix)]
fn exited(pid: u32) -> bool {
    // SAFETY: waitid writes only into `info`.
    unsafe {
        let mut info: libc::siginfo_t = std::mem::zeroed();
        let r = libc::waitid(libc::P_PID, pid as libc::id_t, &mut info, libc::WEXITED | libc::WNOHANG | libc::WNOWAIT);
        r != 0 || info.si_pid() != 0
    }
}

#[cfg(not(unix))]
fn exited(_pid: u32) -> bool {
    false
}

enum StartError {
    NotFound(std::io::Error),
    Failure(BridgeFailure),
}

//! The USD bridge against hostile surroundings, through the `lacquer` command line: files
//! planted in the working directory, output on the bridge's stdout (TF_DEBUG, a wrapper's
//! echo), a Python that hangs or writes garbage or claims a 4 GB frame, an interrupted or
//! killed `lacquer`. Each asserts the exit code, the message, that no bridge process
//! survives and that the temporary folder (TMPDIR, a fresh folder per test) is left empty.
#![cfg(unix)]

mod common;
use common::root;
use std::os::unix::process::ExitStatusExt;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

/// A test's folders: `tmp` is the TMPDIR of every `lacquer` it runs (so the bridge's folder
/// lands there, and its path marks the bridge's processes), `work` holds the stage.
struct Scratch {
    _dir: tempfile::TempDir,
    tmp: PathBuf,
    work: PathBuf,
}

fn scratch() -> Scratch {
    let dir = tempfile::tempdir().unwrap();
    let (tmp, work) = (dir.path().join("tmp"), dir.path().join("work"));
    std::fs::create_dir(&tmp).unwrap();
    std::fs::create_dir(&work).unwrap();
    Scratch { _dir: dir, tmp, work }
}

impl Scratch {
    /// A small stage with one mesh.
    fn stage(&self) -> PathBuf {
        let p = self.work.join("tri.usda");
        std::fs::write(
            &p,
            "#usda 1.0\ndef Mesh \"tri\" {\n    int[] faceVertexCounts = [3]\n    int[] faceVertexIndices = [0, 1, 2]\n    point3f[] points = [(0, 0, 0), (1, 0, 0), (0, 1, 0)]\n}\n",
        )
        .unwrap();
        p
    }

    fn lacquer(&self, args: &[&str], asset: &Path) -> Command {
        let mut c = Command::new(env!("CARGO_BIN_EXE_lacquer"));
        c.current_dir(root()).env("TMPDIR", &self.tmp).args(args).arg(asset);
        c.env_remove("LACQUER_BRIDGE_TEST_OPS").env_remove("LACQUER_PYTHON").env_remove("PYTHONPATH");
        c
    }

    /// A fake `python` (LACQUER_PYTHON): a shell script.
    fn fake_python(&self, name: &str, body: &str) -> PathBuf {
        let p = self.work.join(name);
        std::fs::write(&p, format!("#!/bin/sh\n{body}\n")).unwrap();
        std::fs::set_permissions(&p, std::os::unix::fs::PermissionsExt::from_mode(0o755)).unwrap();
        p
    }

    fn leftovers(&self) -> Vec<PathBuf> {
        std::fs::read_dir(&self.tmp).unwrap().map(|e| e.unwrap().path()).collect()
    }

    /// Processes whose command line names this test's TMPDIR: the bridge (its script lives
    /// there) and anything a fake started with the marker.
    fn bridges(&self) -> Vec<String> {
        let marker = self.tmp.display().to_string();
        let mut out = Vec::new();
        for e in std::fs::read_dir("/proc").unwrap().flatten() {
            if e.file_name().to_string_lossy().parse::<u32>().is_err() {
                continue;
            }
            let Ok(cmdline) = std::fs::read(e.path().join("cmdline")) else {
                continue;
            };
            let cmdline = String::from_utf8_lossy(&cmdline).replace('\0', " ");
            if cmdline.contains(&marker) {
                out.push(format!("{}: {cmdline}", e.file_name().to_string_lossy()));
            }
        }
        out
    }

    /// No bridge process survives (a killed one may take a moment to go) and TMPDIR is empty.
    fn assert_clean(&self, what: &str) {
        let t = Instant::now();
        while !self.bridges().is_empty() && t.elapsed() < Duration::from_secs(5) {
            std::thread::sleep(Duration::from_millis(50));
        }
        assert!(self.bridges().is_empty(), "{what}: bridge processes survive: {:?}", self.bridges());
        assert!(self.leftovers().is_empty(), "{what}: left in TMPDIR: {:?}", self.leftovers());
    }
}

/// What a finished `lacquer` did: its status, stdout + stderr, wall time and peak resident
/// memory (its own, from wait4).
struct Run {
    status: ExitStatus,
    text: String,
    wall: Duration,
    peak_mib: f64,
}

fn run(mut cmd: Command) -> Run {
    let dir = tempfile::tempdir().unwrap();
    let (out, err) = (dir.path().join("out"), dir.path().join("err"));
    cmd.stdout(std::fs::File::create(&out).unwrap()).stderr(std::fs::File::create(&err).unwrap());
    let t = Instant::now();
    // Reaped by wait4 below, which also gives its peak memory.
    #[allow(clippy::zombie_processes)]
    let child = cmd.spawn().unwrap();
    let (status, peak_mib) = wait4(child.id());
    let wall = t.elapsed();
    let text = format!("{}{}", std::fs::read_to_string(out).unwrap(), std::fs::read_to_string(err).unwrap());
    Run { status, text, wall, peak_mib }
}

fn wait4(pid: u32) -> (ExitStatus, f64) {
    let mut status = 0;
    // SAFETY: wait4 only writes into the two values passed.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    let r = unsafe { libc::wait4(pid as libc::pid_t, &mut status, 0, &mut usage) };
    assert_eq!(r, pid as libc::pid_t);
    (ExitStatus::from_raw(status), usage.ru_maxrss as f64 / 1024.0)
}

fn venv_python() -> PathBuf {
    root().join(".venv/bin/python")
}

#[test]
fn modules_planted_in_the_working_directory_are_never_imported() {
    let s = scratch();
    let stage = s.stage();
    // Where `python -c` in the caller's folder would have imported them from.
    let cwd = s.work.join("cwd");
    std::fs::create_dir_all(cwd.join("pxr")).unwrap();
    let marker = s.work.join("planted-code-ran");
    let plant = format!("open({:?}, 'a').write(__name__ + '\\n')\n", marker.display().to_string());
    for m in ["json.py", "re.py", "struct.py", "pxr/__init__.py"] {
        std::fs::write(cwd.join(m), &plant).unwrap();
    }
    let r = run({
        let mut c = s.lacquer(&["inspect"], &stage);
        c.current_dir(&cwd);
        c
    });
    assert!(r.status.success(), "{}", r.text);
    assert!(r.text.contains("1 meshes"), "{}", r.text);
    assert!(!marker.exists(), "planted modules ran: {}", std::fs::read_to_string(&marker).unwrap_or_default());
    s.assert_clean("a successful import");

    // A failing one leaves nothing either.
    let bad = s.work.join("bad.usda");
    std::fs::write(&bad, "#usda 1.0\ndef Xform \"a\" {\n").unwrap();
    let r = run(s.lacquer(&["inspect"], &bad));
    assert_eq!(r.status.code(), Some(3), "{}", r.text);
    s.assert_clean("a failing import");
}

#[test]
fn pythonpath_is_honoured_after_the_standard_library() {
    let s = scratch();
    let stage = s.stage();
    // A Python without usd-core, which finds it only through PYTHONPATH (a studio's install).
    let venv = s.work.join("bare-venv");
    let ok = Command::new("python3").args(["-m", "venv", "--without-pip"]).arg(&venv).status().unwrap();
    assert!(ok.success());
    let o = Command::new(venv_python())
        .args(["-c", "import os, pxr; print(os.path.dirname(os.path.dirname(pxr.__file__)))"])
        .output()
        .unwrap();
    let site = String::from_utf8(o.stdout).unwrap().trim().to_string();
    // An entry before it with modules that usd-core imports from the standard library after
    // the bridge has put PYTHONPATH on sys.path: they must not replace the standard library's.
    let shadow = s.work.join("shadow");
    std::fs::create_dir(&shadow).unwrap();
    let marker = s.work.join("shadow-ran");
    for m in ["platform.py", "inspect.py", "contextlib.py", "json.py"] {
        std::fs::write(shadow.join(m), format!("open({:?}, 'a').write(__name__ + '\\n')\n", marker.display().to_string()))
            .unwrap();
    }
    let pythonpath = std::env::join_paths([shadow.as_path(), Path::new(&site)]).unwrap();

    let mut c = s.lacquer(&["inspect"], &stage);
    c.env("LACQUER_PYTHON", venv.join("bin/python"));
    let without = run(c);
    assert_eq!(without.status.code(), Some(6), "{}", without.text);
    assert!(without.text.contains("cannot import pxr"), "{}", without.text);

    let mut c = s.lacquer(&["inspect"], &stage);
    c.env("LACQUER_PYTHON", venv.join("bin/python")).env("PYTHONPATH", &pythonpath);
    let with = run(c);
    assert!(with.status.success(), "{}", with.text);
    assert!(
        !marker.exists(),
        "modules on PYTHONPATH replaced the standard library's: {}",
        std::fs::read_to_string(&marker).unwrap_or_default()
    );
    s.assert_clean("imports through PYTHONPATH");
}

#[test]
fn output_on_the_bridges_stdout_cannot_corrupt_the_protocol() {
    let s = scratch();
    let stage = s.stage();
    // usd-core's debug output goes to stdout (some 300 lines for this).
    let mut c = s.lacquer(&["inspect"], &stage);
    c.env("TF_DEBUG", "PLUG_* SDF_LAYER");
    let r = run(c);
    assert!(r.status.success() && r.text.contains("1 meshes"), "{}", r.text);

    // A wrapper that prints (even something like a frame) before it starts Python.
    let wrapper = s.fake_python(
        "python-wrapper",
        &format!(
            "echo 'studio python wrapper 1.2'\nprintf 'LQUB\\377\\377\\377\\377'\nexec {:?} \"$@\"",
            venv_python().display().to_string()
        ),
    );
    let mut c = s.lacquer(&["inspect"], &stage);
    c.env("LACQUER_PYTHON", &wrapper);
    let r = run(c);
    assert!(r.status.success() && r.text.contains("1 meshes"), "{}", r.text);
    s.assert_clean("noisy bridges");
}

#[test]
fn a_broken_or_hung_bridge_fails_in_seconds_without_allocating_what_it_claims() {
    let s = scratch();
    let stage = s.stage();
    let marker = s.tmp.display().to_string();
    // Each fake leaves a Python of its own behind it in its process group (the marker in its
    // command line), which must die with it.
    let linger = format!("python3 -c 'import time; time.sleep(60)' {marker:?} 3<&- 4>&- &");
    let cases: &[(&str, &str, &[&str])] = &[
        ("garbage", "printf 'Traceback (most recent call last):\\n' >&4", &["protocol error", "not the magic word \"LQUB\""]),
        ("4 GB frame", "printf 'LQUB\\377\\377\\377\\377' >&4", &["protocol error", "claims 4294967295 bytes, over the limit of 2147483648"]),
        ("2 GB frame, cut short", "printf 'LQUB\\377\\377\\377\\177' >&4; exec 4>&-", &["cut short after 0 bytes"]),
        ("silence", "", &["did not answer the handshake (Python starting and importing usd-core) within 2.0 s (--usd-handshake-timeout sets the limit)"]),
    ];
    for (name, body, expect) in cases {
        let fake = s.fake_python(&format!("python-{}", name.replace(' ', "-")), &format!("{linger}\n{body}\nsleep 60"));
        let mut c = s.lacquer(&["inspect", "--usd-handshake-timeout", "2"], &stage);
        c.env("LACQUER_PYTHON", &fake);
        let r = run(c);
        assert_eq!(r.status.code(), Some(6), "{name}: {}", r.text);
        for e in *expect {
            assert!(r.text.contains(e), "{name}: no `{e}` in: {}", r.text);
        }
        assert!(r.text.contains("tri.usda: the USD bridge failed"), "{name}: names the file: {}", r.text);
        assert!(r.wall < Duration::from_secs(10), "{name}: {:?}", r.wall);
        assert!(r.peak_mib < 200.0, "{name}: peak memory {} MiB", r.peak_mib);
        s.assert_clean(name);
    }
}

/// Starts `lacquer inspect` of a stage whose import sleeps a minute (the test-only switch),
/// and waits until its bridge is working on it: running, handshake done (its folder gone).
fn slow_inspect(s: &Scratch, extra: &[&str]) -> std::process::Child {
    let stage = s.stage();
    let mut c = s.lacquer(&["inspect"], &stage);
    c.args(extra).env("LACQUER_BRIDGE_TEST_OPS", "1").env("LACQUER_BRIDGE_TEST_IMPORT_SLEEP", "60");
    c.stdout(Stdio::null()).stderr(Stdio::piped());
    let child = c.spawn().unwrap();
    let t = Instant::now();
    while s.bridges().is_empty() || !s.leftovers().is_empty() {
        assert!(t.elapsed() < Duration::from_secs(60), "the bridge did not start: {:?}", s.bridges());
        std::thread::sleep(Duration::from_millis(50));
    }
    std::thread::sleep(Duration::from_millis(300));
    child
}

fn signal(child: &std::process::Child, sig: i32) {
    // SAFETY: kill has no memory effects.
    assert_eq!(unsafe { libc::kill(child.id() as libc::pid_t, sig) }, 0);
}

#[test]
fn an_interrupted_or_killed_lacquer_leaves_no_bridge_and_no_folder() {
    for (sig, code) in [(libc::SIGINT, 130), (libc::SIGTERM, 143)] {
        let s = scratch();
        let child = slow_inspect(&s, &[]);
        let t = Instant::now();
        signal(&child, sig);
        let o = child.wait_with_output().unwrap();
        assert_eq!(o.status.code(), Some(code), "signal {sig}: {}", String::from_utf8_lossy(&o.stderr));
        assert!(t.elapsed() < Duration::from_secs(5), "{:?}", t.elapsed());
        s.assert_clean(&format!("signal {sig}"));
    }

    // SIGKILL: nothing runs in lacquer, the kernel kills the bridge (PR_SET_PDEATHSIG).
    let s = scratch();
    let mut child = slow_inspect(&s, &[]);
    signal(&child, libc::SIGKILL);
    assert_eq!(child.wait().unwrap().signal(), Some(libc::SIGKILL));
    s.assert_clean("SIGKILL");

    // Ctrl-C while the bridge is still starting: its folder exists then, and goes too.
    let s = scratch();
    let stage = s.stage();
    let fake = s.fake_python(
        "python-slow-start",
        &format!("python3 -c 'import time; time.sleep(60)' {:?}", s.tmp.display().to_string()),
    );
    let mut c = s.lacquer(&["inspect"], &stage);
    c.env("LACQUER_PYTHON", &fake).stdout(Stdio::null()).stderr(Stdio::null());
    let child = c.spawn().unwrap();
    let t = Instant::now();
    while s.bridges().is_empty() {
        assert!(t.elapsed() < Duration::from_secs(30));
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(!s.leftovers().is_empty(), "the bridge's folder exists while it starts");
    signal(&child, libc::SIGINT);
    assert_eq!(child.wait_with_output().unwrap().status.code(), Some(130));
    s.assert_clean("Ctrl-C during the handshake");
}

#[test]
fn a_stage_past_usd_timeout_fails_in_seconds() {
    let s = scratch();
    let child = slow_inspect(&s, &["--usd-timeout", "1.5"]);
    let t = Instant::now();
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(6), "{err}");
    assert!(
        err.contains("tri.usda: the USD bridge failed")
            && err.contains("within 1.5 s (--usd-timeout sets the limit); it was killed"),
        "{err}"
    );
    assert!(t.elapsed() < Duration::from_secs(10), "{:?}", t.elapsed());
    s.assert_clean("a request past its timeout");

    let o = s.lacquer(&["inspect", "--usd-timeout", "0"], &s.stage()).output().unwrap();
    assert_eq!(o.status.code(), Some(64), "{}", String::from_utf8_lossy(&o.stderr));
}

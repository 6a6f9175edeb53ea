//! Without Python, or with a Python that lacks usd-core: clear errors saying what to
//! install. Its own test binary: it sets LACQUER_PYTHON for the whole process.

use std::path::Path;

use lacquer_importer::{load, usd, ImportError, ImportOptions};

#[test]
#[cfg_attr(not(unix), ignore = "the fake interpreters are shell scripts and the venv layout is Unix's")]
fn no_python_and_no_usd_core_say_what_to_install() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("a.usda");
    std::fs::write(&p, "#usda 1.0\ndef Xform \"a\" {}\n").unwrap();

    // A Python that does not exist.
    std::env::set_var("LACQUER_PYTHON", dir.path().join("no-such-python"));
    let e = load(&p, &ImportOptions::default()).unwrap_err();
    let text = e.to_string();
    assert!(matches!(e, ImportError::UsdToolMissing { .. }) && e.is_tool_failure(), "{e:?}");
    assert!(text.starts_with(&p.display().to_string()) && text.contains("no Python to run the USD bridge"), "{text}");
    assert!(text.contains("usd-core==26.11"), "{text}");

    // A real Python without pxr: a fresh venv (no usd-core in it).
    let venv = dir.path().join("venv");
    let ok = std::process::Command::new("python3").args(["-m", "venv", "--without-pip"]).arg(&venv).status().unwrap();
    assert!(ok.success());
    let python = venv.join("bin/python");
    std::env::set_var("LACQUER_PYTHON", &python);
    usd::stop_bridge();
    let e = load(&p, &ImportOptions::default()).unwrap_err();
    let text = e.to_string();
    assert!(matches!(e, ImportError::UsdToolMissing { .. }), "{e:?}");
    assert!(text.contains("cannot import pxr") && text.contains(&python.display().to_string()), "{text}");
    assert!(text.contains("scripts/setup") && text.contains(".venv/bin/pip install usd-core==26.11"), "{text}");

    #[cfg(unix)]
    fake_bridges_fail_clearly(dir.path(), &p);

    // LACQUER_VENV names a virtual environment: one without an interpreter is named.
    std::env::remove_var("LACQUER_PYTHON");
    std::env::set_var("LACQUER_VENV", dir.path().join("no-venv"));
    usd::stop_bridge();
    let e = load(&p, &ImportOptions::default()).unwrap_err();
    assert!(e.to_string().contains(&dir.path().join("no-venv").display().to_string()), "{e}");
    let repo_venv = Path::new(env!("CARGO_MANIFEST_DIR")).join("../.venv");
    std::env::set_var("LACQUER_VENV", &repo_venv);
    usd::stop_bridge();
    load(&p, &ImportOptions::default()).unwrap();

    // Neither variable: the `.venv` found from this test's executable (target/*/deps) up
    // to the repository, at run time (python3 on PATH has no usd-core here).
    std::env::remove_var("LACQUER_VENV");
    usd::stop_bridge();
    let found = usd::client::python_candidates();
    let venv_of = |python: &Path| python.parent().and_then(Path::parent).and_then(|v| v.canonicalize().ok());
    assert_eq!(venv_of(&found[0]), repo_venv.canonicalize().ok(), "{found:?} from {:?}", std::env::current_exe());
    load(&p, &ImportOptions::default()).unwrap();
}

/// A bridge that speaks another protocol, and one that dies before its hello.
#[cfg(unix)]
fn fake_bridges_fail_clearly(dir: &Path, p: &Path) {
    // A bridge that speaks another protocol is refused, naming both versions.
    let fake = dir.join("fake-python");
    std::fs::write(
        &fake,
        "#!/usr/bin/env python3\nimport json, os, struct, time\nb = json.dumps({'bridge': 'lacquer-usd', 'protocol': 99}).encode()\nos.write(4, b'LQUB' + struct.pack('<I', len(b)) + b)\ntime.sleep(30)\n",
    )
    .unwrap();
    std::fs::set_permissions(&fake, std::os::unix::fs::PermissionsExt::from_mode(0o755)).unwrap();
    std::env::set_var("LACQUER_PYTHON", &fake);
    usd::stop_bridge();
    let e = load(p, &ImportOptions::default()).unwrap_err();
    assert!(matches!(e, ImportError::UsdBridge { .. }), "{e:?}");
    assert!(e.to_string().contains("speaks protocol 99, this lacquer speaks 2"), "{e}");

    // One that dies before its hello: an error with its stderr, not a hang.
    std::fs::write(&fake, "#!/bin/sh\necho 'Fatal Python error: broken install' >&2\nexit 1\n").unwrap();
    usd::stop_bridge();
    let t = std::time::Instant::now();
    let e = load(p, &ImportOptions::default()).unwrap_err();
    assert!(t.elapsed() < std::time::Duration::from_secs(10));
    assert!(e.to_string().contains("broken install") && e.to_string().contains("handshake"), "{e}");
}

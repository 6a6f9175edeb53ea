//! Without Python, or with a Python that lacks usd-core: clear errors saying what to
//! install. Its own test binary: it sets LACQUER_PYTHON for the whole process.

use std::path::Path;

use lacquer_importer::{load, usd, ImportError, ImportOptions};

#[test]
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

    // The project's venv again: works.
    std::env::set_var("LACQUER_PYTHON", Path::new(env!("CARGO_MANIFEST_DIR")).join("../.venv/bin/python"));
    load(&p, &ImportOptions::default()).unwrap();
}

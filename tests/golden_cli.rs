//! `lacquer golden check` against the checked-in goldens, an altered golden and a
//! missing one, and `golden diff`, with the real idiff (without it they fail: `check`
//! exits 6). The renders need the renderer (lavapipe is enough). Outputs go to temporary
//! folders; nothing here writes into samples/.

mod common;
use common::{lacquer, root, text};
use std::path::{Path, PathBuf};
use std::process::Output;

use serde_json::Value;

fn check(manifest: &Path, out: &Path, samples: &[&str]) -> Output {
    let mut c = lacquer();
    c.args(["golden", "check", "--manifest"]).arg(manifest).arg("--out").arg(out);
    for s in samples {
        c.args(["--sample", s]);
    }
    c.output().unwrap()
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let target = to.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            copy_dir(&e.path(), &target);
        } else {
            std::fs::copy(e.path(), &target).unwrap();
        }
    }
}

/// A copy of samples/ (manifest, assets, goldens) in a temporary folder.
fn samples_copy() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    copy_dir(&root().join("samples"), dir.path());
    dir
}

fn report(out: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap()
}

fn all_frames(r: &Value) -> Vec<&Value> {
    r["samples"].as_array().unwrap().iter().flat_map(|s| s["frames"].as_array().unwrap()).collect()
}

#[test]
fn checked_in_goldens_pass() {
    let out = tempfile::tempdir().unwrap();
    let o = check(&root().join("samples/golden.toml"), out.path(), &[]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let r = report(out.path());
    assert_eq!(r["status"], "pass");
    let frames = all_frames(&r);
    assert!(!frames.is_empty());
    assert_eq!(r["totals"]["frames"].as_u64().unwrap() as usize, frames.len());
    assert_eq!(r["totals"]["pass"], r["totals"]["frames"]);
    for f in &frames {
        assert_eq!(f["status"], "pass", "{f}");
        assert_eq!(f["idiff_exit"], 0, "{f}");
        let fig = &f["figures"];
        for key in ["mean_error", "rms_error", "max_error"] {
            assert!(fig[key].is_number(), "{key} missing in {f}");
        }
        assert!(fig["psnr"].is_number() || fig["psnr"].is_null(), "{f}");
        assert!(f["bad_texels"]["texels"] == 0, "{f}");
        for png in ["png_golden", "png_new", "png_diff"] {
            let rel = f[png].as_str().unwrap_or_else(|| panic!("{png} missing in {f}"));
            assert!(out.path().join(rel).is_file(), "{rel}");
        }
    }
    let junit = std::fs::read_to_string(out.path().join("junit.xml")).unwrap();
    assert_eq!(junit.matches("<testcase ").count(), frames.len(), "{junit}");
    assert!(!junit.contains("<failure"), "{junit}");
    let html = std::fs::read_to_string(out.path().join("index.html")).unwrap();
    assert_eq!(html.matches("<tr class=").count(), frames.len());
    assert!(html.contains("_diff.png") && html.contains("_golden.png") && html.contains("_new.png"));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert_eq!(stdout.lines().filter(|l| l.starts_with("PASS ")).count(), frames.len(), "{stdout}");
    assert!(stdout.contains("-> PASS"), "{stdout}");
}

/// Adds `amount` to a 24x24 block of the golden's first RGBA layer.
fn brighten(path: &Path, amount: f32) {
    let img = lacquer_importer::decode_exr(&std::fs::read(path).unwrap()).unwrap();
    let (w, h, mut data) = (img.width as usize, img.height as usize, img.pixels);
    for y in h / 3..h / 3 + 24 {
        for x in w / 3..w / 3 + 24 {
            for c in &mut data[y * w + x][..3] {
                *c += amount;
            }
        }
    }
    std::fs::remove_file(path).unwrap();
    exr::prelude::write_rgba_file(path, w, h, |x, y| {
        let [r, g, b, a] = data[y * w + x];
        (r, g, b, a)
    })
    .unwrap();
}

fn first_sample_and_frame(manifest: &Path) -> (String, PathBuf) {
    let text = std::fs::read_to_string(manifest).unwrap();
    let doc: toml::Table = toml::from_str(&text).unwrap();
    let name = doc["sample"].as_array().unwrap()[0]["name"].as_str().unwrap().to_string();
    let dir = manifest.parent().unwrap().join("goldens").join(&name);
    let mut frames: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e} (bless the goldens first)", dir.display()))
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "exr"))
        .collect();
    frames.sort();
    (name, frames.remove(0))
}

#[test]
fn an_altered_golden_fails_with_a_junit_failure() {
    let samples = samples_copy();
    let manifest = samples.path().join("golden.toml");
    let (name, golden) = first_sample_and_frame(&manifest);
    brighten(&golden, 2.0);
    let out = tempfile::tempdir().unwrap();
    let o = check(&manifest, out.path(), &[&name]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    let junit = std::fs::read_to_string(out.path().join("junit.xml")).unwrap();
    assert_eq!(junit.matches("<failure").count(), 1, "{junit}");
    assert!(junit.contains("mean ") && junit.contains("psnr"), "the failure carries idiff's figures: {junit}");
    let r = report(out.path());
    assert_eq!(r["status"], "fail");
    assert_eq!(r["totals"]["fail"], 1);
    let failed: Vec<&Value> = all_frames(&r).into_iter().filter(|f| f["status"] == "fail").collect();
    assert!(failed[0]["figures"]["max_error"].as_f64().unwrap() > 1.0, "{}", failed[0]);
    assert!(Path::new(failed[0]["diff"].as_str().unwrap()).is_file());
    assert!(String::from_utf8_lossy(&o.stdout).contains("-> FAIL"), "{}", text(&o));
}

#[test]
fn a_missing_golden_fails_with_the_bless_hint() {
    let samples = samples_copy();
    let manifest = samples.path().join("golden.toml");
    let (name, golden) = first_sample_and_frame(&manifest);
    std::fs::remove_file(&golden).unwrap();
    let out = tempfile::tempdir().unwrap();
    let o = check(&manifest, out.path(), &[&name]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(String::from_utf8_lossy(&o.stdout).contains("lacquer golden bless"), "{}", text(&o));
    let junit = std::fs::read_to_string(out.path().join("junit.xml")).unwrap();
    assert!(junit.contains("<failure") && junit.contains("golden bless"), "{junit}");
}

#[test]
fn a_bad_manifest_is_bad_input_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let manifest = dir.path().join("broken.toml");
    std::fs::write(
        &manifest,
        "[[sample]]\nname = \"x\"\nasset = \"x.glb\"\nsize = \"8x8\"\nturntable = 2\nframes = 5\nfail = 0.1\n",
    )
    .unwrap();
    let o = check(&manifest, &dir.path().join("out"), &[]);
    assert_eq!(o.status.code(), Some(3), "{}", text(&o));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("broken.toml") && err.contains("frame 5"), "{err}");
}

#[test]
fn no_idiff_on_path_says_how_to_install_it() {
    let empty = tempfile::tempdir().unwrap();
    let out = tempfile::tempdir().unwrap();
    let o = lacquer()
        .env("PATH", empty.path())
        .args(["golden", "check", "--manifest", "samples/golden.toml", "--out"])
        .arg(out.path())
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(6), "{}", text(&o));
    assert!(String::from_utf8_lossy(&o.stderr).contains("apt-get install openimageio-tools"), "{}", text(&o));
}

/// `golden diff`: idiff's verdict on two files, with `check`'s exit codes.
#[test]
fn golden_diff_reads_idiffs_verdict() {
    let samples = samples_copy();
    let (_, golden) = first_sample_and_frame(&samples.path().join("golden.toml"));
    let diff =
        |a: &Path, b: &Path, extra: &[&str]| lacquer().args(["golden", "diff"]).arg(a).arg(b).args(extra).output().unwrap();
    let o = diff(&golden, &golden, &["--fail", "0", "--json"]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let j: Value = serde_json::from_slice(&o.stdout).unwrap_or_else(|e| panic!("{e}: {}", text(&o)));
    assert_eq!((j["status"].as_str(), j["idiff_exit"].as_i64()), (Some("pass"), Some(0)), "{j}");
    assert_eq!(j["figures"]["max_error"], 0.0, "{j}");

    let altered = samples.path().join("altered.exr");
    std::fs::copy(&golden, &altered).unwrap();
    brighten(&altered, 2.0);
    // 24x24 of 128x128 pixels (3.5 %) differ by 2.
    let o = diff(&golden, &altered, &["--fail", "0.1"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("Max error") && stdout.lines().any(|l| l.starts_with("FAIL ")), "{stdout}");
    let out = samples.path().join("d.exr");
    let o = diff(&golden, &altered, &["--fail", "0.1", "--failpercent", "5", "--diff", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1), "within the allowed share: a warning: {}", text(&o));
    assert!(out.is_file(), "the difference image");
    let o = diff(&golden, &altered, &["--fail", "0.1", "--failpercent", "5", "--hardfail", "1"]);
    assert_eq!(o.status.code(), Some(2), "an error over --hardfail: {}", text(&o));

    let o = diff(&golden, &samples.path().join("missing.exr"), &["--fail", "0.1"]);
    assert_eq!(o.status.code(), Some(3), "{}", text(&o));
    assert!(String::from_utf8_lossy(&o.stderr).contains("missing.exr"), "{}", text(&o));
}

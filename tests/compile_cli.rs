//! `lacquer compile`'s output: reproducible folders (fixed variant hashes, no wall-clock
//! figures unless --timings), JSON alone on stdout with --json, the folder written whole
//! or not at all, and SPIR-V counts after spirv-opt -O, marked when it is missing.

mod common;
use common::{lacquer, text};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Output;

use serde_json::Value;

fn compile(asset: &str, out: &Path, extra: &[&str]) -> Output {
    lacquer().arg("compile").arg(asset).arg("--out").arg(out).args(extra).output().unwrap()
}

/// Every file of a folder with its bytes.
fn folder(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| {
            let e = e.unwrap();
            (e.file_name().to_string_lossy().into_owned(), std::fs::read(e.path()).unwrap())
        })
        .collect()
}

/// The names in a folder, sorted.
fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> =
        std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    v.sort();
    v
}

#[test]
fn compiling_twice_writes_the_same_bytes() {
    let tmp = tempfile::tempdir().unwrap();
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    // Every blend path, shared and inlined variants, thin film, refraction.
    for out in [&a, &b] {
        let o = compile("samples/talk_materials.glb", out, &[]);
        assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    }
    let (fa, fb) = (folder(&a), folder(&b));
    assert_eq!(fa.keys().collect::<Vec<_>>(), fb.keys().collect::<Vec<_>>());
    assert!(fa.len() > 20, "{:?}", fa.keys());
    for (name, bytes) in &fa {
        assert!(bytes == &fb[name], "{name} differs between two runs");
    }
    let stats: Value = serde_json::from_slice(&fa["stats.json"]).unwrap();
    for m in stats.as_array().unwrap() {
        for key in ["compile_ms", "frame_ms_1080p", "frame_ms_512", "frame_samples"] {
            assert!(m.get(key).is_none(), "{key} written without --timings: {m}");
        }
        assert!(m["spirv_instructions_opt"].as_u64().unwrap() < m["spirv_instructions"].as_u64().unwrap(), "{m}");
        assert!(m["spirv_opt"].as_str().unwrap().contains("SPIRV-Tools"), "{m}");
    }
    // With --timings the files carry them (frame times measured on the device).
    let c = tmp.path().join("c");
    let o = compile("samples/textured_normal.glb", &c, &["--timings", "--timing-frames", "1"]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let stats: Value = serde_json::from_slice(&folder(&c)["stats.json"]).unwrap();
    let m = &stats[0];
    assert!(m["compile_ms"].as_f64().unwrap() > 0.0 && m["frame_ms_512"].as_f64().unwrap() > 0.0, "{m}");
    let o = lacquer().args(["compile", "samples/textured_normal.glb", "--json", "--timings"]).output().unwrap();
    assert_eq!(o.status.code(), Some(64), "{}", text(&o));
}

#[test]
fn stats_with_json_prints_only_json_on_stdout() {
    let o = lacquer()
        .args(["compile", "samples/clearcoat_sweep.glb", "--stats", "--json", "--timing-frames", "0"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let all: Value =
        serde_json::from_slice(&o.stdout).unwrap_or_else(|e| panic!("stdout is not JSON alone ({e}):\n{}", text(&o)));
    let n = all.as_array().unwrap().len();
    assert!(n >= 2, "{all}");
    // The table is on stderr, one row per material.
    let err = String::from_utf8_lossy(&o.stderr);
    let header =
        err.lines().position(|l| l.starts_with("material") && l.contains("spirv-O")).unwrap_or_else(|| panic!("{}", text(&o)));
    for m in all.as_array().unwrap() {
        let name: String = m["material"].as_str().unwrap().chars().take(36).collect();
        assert!(err.lines().skip(header + 1).any(|l| l.starts_with(&name)), "no row for {name}:\n{err}");
    }
    // Alone, --stats prints the table on stdout.
    let o = lacquer().args(["compile", "samples/clearcoat_sweep.glb", "--stats", "--timing-frames", "0"]).output().unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    assert!(String::from_utf8_lossy(&o.stdout).starts_with("material"), "{}", text(&o));
}

#[test]
fn the_output_folder_is_replaced_whole_or_left_alone() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("shaders");
    let o = compile("samples/clearcoat_sweep.glb", &out, &[]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let first = folder(&out);
    // An earlier run's shader that this run does not write goes with the old folder.
    std::fs::write(out.join("099_stale.wgsl"), "old").unwrap();
    let o = compile("samples/textured_normal.glb", &out, &[]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let second = folder(&out);
    assert_eq!(
        second.keys().collect::<Vec<_>>(),
        ["000_checker_tiles_with_domes.json", "000_checker_tiles_with_domes.wgsl", "stats.json"]
    );
    assert_eq!(names(tmp.path()), ["shaders"], "nothing left beside the folder");

    // A folder holding a file compile does not write is not replaced.
    std::fs::write(out.join("notes.txt"), "mine").unwrap();
    let o = compile("samples/clearcoat_sweep.glb", &out, &[]);
    assert_eq!(o.status.code(), Some(5), "{}", text(&o));
    assert!(text(&o).contains("notes.txt"), "{}", text(&o));
    let mut kept = second.clone();
    kept.insert("notes.txt".into(), b"mine".to_vec());
    assert_eq!(folder(&out), kept);
    assert_ne!(first, second);

    // --out is a file: refused, the file unchanged, nothing written beside it.
    let file = tmp.path().join("file");
    std::fs::write(&file, "x").unwrap();
    let o = compile("samples/clearcoat_sweep.glb", &file, &[]);
    assert_eq!(o.status.code(), Some(5), "{}", text(&o));
    assert!(text(&o).contains(&file.display().to_string()), "{}", text(&o));
    assert_eq!(std::fs::read(&file).unwrap(), b"x");
    assert_eq!(names(tmp.path()), ["file", "shaders"]);
}

#[test]
fn a_missing_spirv_opt_is_said_never_a_zero() {
    let tmp = tempfile::tempdir().unwrap();
    let out: PathBuf = tmp.path().join("shaders");
    let o = lacquer()
        .env("LACQUER_SPIRV_OPT", "/nonexistent/spirv-opt")
        .args(["compile", "samples/textured_normal.glb", "--stats", "--timing-frames", "0", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let marker = "not measured: spirv-opt not found";
    assert!(String::from_utf8_lossy(&o.stderr).contains(marker), "{}", text(&o));
    let table = String::from_utf8_lossy(&o.stdout);
    assert!(table.contains(" n/a ") && table.contains(&format!("spirv-O, frag-O: {marker}")), "{}", text(&o));
    let stats: Value = serde_json::from_slice(&folder(&out)["stats.json"]).unwrap();
    let m = &stats[0];
    assert!(m["spirv_instructions_opt"].is_null() && m["fragment_instructions_opt"].is_null(), "{m}");
    assert!(m["spirv_opt"].as_str().unwrap().starts_with(marker), "{m}");
    assert!(m["spirv_instructions"].as_u64().unwrap() > 0, "{m}");
}

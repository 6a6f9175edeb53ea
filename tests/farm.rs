//! The farm without Slurm: every engine's job files against golden files (Deadline 10's
//! job and plugin info, the Kubernetes Indexed Job, GNU parallel's script, Slurm's and
//! OpenJD's), the Kubernetes Job against its schema (kubernetes-validate), the OpenJD
//! template through `openjd check` and `openjd run` end to end, GNU parallel end to end,
//! and `farm task` / `farm verify` on bad plans and indices.
//!
//! LACQUER_BLESS_JOBS=1 rewrites the golden job files (review the diff).

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use common::*;

const LACQUER_ON_THE_FARM: &str = "/opt/lacquer/bin/lacquer";

fn venv_tool(name: &str) -> PathBuf {
    let p = root().join(".venv/bin").join(name);
    assert!(p.is_file(), "{} is missing: run scripts/setup", p.display());
    p
}

/// A manifest of two samples, tiny frames, in `dir`.
fn manifest(dir: &Path, turntable: u32) -> PathBuf {
    let m = dir.join("turntables.toml");
    std::fs::write(
        &m,
        format!(
            "out = \"renders/{{name}}\"\n[defaults]\nturntable = {turntable}\nsize = \"24x16\"\n\n[[asset]]\npath = \"{r}/samples/ext_sheen.glb\"\nname = \"sheen\"\n\n[[asset]]\npath = \"{r}/samples/textured_normal.glb\"\nframes = \"1-{}\"\n",
            turntable - 1,
            r = root().display()
        ),
    )
    .unwrap();
    m
}

fn plan(dir: &Path, engine: &str, chunk: u32, extra: &[&str]) -> PathBuf {
    let jobs = dir.join(format!("jobs-{engine}"));
    let o = lacquer()
        .args(["farm", "plan"])
        .arg(manifest(dir, 5))
        .args(["--engine", engine, "--chunk", &chunk.to_string(), "--out"])
        .arg(&jobs)
        .args(extra)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    jobs
}

fn read_plan(jobs: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(jobs.join("plan.json")).unwrap()).unwrap()
}

#[test]
fn every_engines_job_files_match_their_goldens() {
    let dir = tempfile::tempdir().unwrap();
    let tmp = dir.path().canonicalize().unwrap().display().to_string();
    let golden_root = root().join("tests/farm_jobs");
    for engine in ["slurm", "openjd", "deadline", "k8s", "parallel"] {
        let jobs = plan(dir.path(), engine, 2, &["--lacquer", LACQUER_ON_THE_FARM, "--cpus", "2"]);
        let p = read_plan(&jobs);
        // sheen: 0-4 in 3 tasks; textured_normal: 1-4 in 2.
        let tasks: Vec<(String, u64, u64)> = p["tasks"]
            .as_array()
            .unwrap()
            .iter()
            .map(|t| {
                let part = &t["parts"][0];
                (part["job"].as_str().unwrap().into(), part["first"].as_u64().unwrap(), part["last"].as_u64().unwrap())
            })
            .collect();
        let want: Vec<(String, u64, u64)> =
            [("sheen", 0, 1), ("sheen", 2, 3), ("sheen", 4, 4), ("textured_normal", 1, 2), ("textured_normal", 3, 4)]
                .iter()
                .map(|(j, a, b)| (j.to_string(), *a, *b))
                .collect();
        assert_eq!(tasks, want, "{engine}");
        for name in walk(&jobs) {
            if name == "plan.json" {
                continue;
            }
            let text = std::fs::read_to_string(jobs.join(&name)).unwrap().replace(&tmp, "@TMP@");
            let golden = golden_root.join(engine).join(&name);
            if std::env::var_os("LACQUER_BLESS_JOBS").is_some() {
                std::fs::create_dir_all(golden.parent().unwrap()).unwrap();
                std::fs::write(&golden, &text).unwrap();
            }
            let want = std::fs::read_to_string(&golden)
                .unwrap_or_else(|e| panic!("{}: {e} (LACQUER_BLESS_JOBS=1 writes it)", golden.display()));
            assert!(text == want, "{engine}/{name} differs from {}:\n{text}", golden.display());
        }
    }
}

/// Files under `dir`, relative, sorted (logs left out).
fn walk(dir: &Path) -> Vec<String> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).unwrap().flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if e.path().is_dir() {
            if name != "logs" {
                out.extend(walk(&e.path()).into_iter().map(|n| format!("{name}/{n}")));
            }
        } else {
            out.push(name);
        }
    }
    out.sort();
    out
}

#[test]
fn the_kubernetes_job_passes_its_schema() {
    let dir = tempfile::tempdir().unwrap();
    let jobs = plan(dir.path(), "k8s", 2, &[]);
    let o = Command::new(venv_tool("kubernetes-validate"))
        .args(["--strict", "-k", "1.33.0"])
        .arg(jobs.join("job.yaml"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    // It does check: a field the schema lacks is refused.
    let broken = dir.path().join("broken.yaml");
    std::fs::write(
        &broken,
        std::fs::read_to_string(jobs.join("job.yaml")).unwrap().replace("completionMode:", "completionMood:"),
    )
    .unwrap();
    let o = Command::new(venv_tool("kubernetes-validate")).args(["--strict", "-k", "1.33.0"]).arg(&broken).output().unwrap();
    assert!(!o.status.success(), "{}", text(&o));
}

#[test]
fn openjd_checks_and_runs_the_template_chunked_by_frame_range() {
    let dir = tempfile::tempdir().unwrap();
    let jobs = plan(dir.path(), "openjd", 2, &[]);
    let template = jobs.join("template.json");
    let o = Command::new(venv_tool("openjd")).arg("check").arg(&template).output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let o = Command::new(venv_tool("openjd"))
        .arg("run")
        .arg(&template)
        .env("LACQUER_CACHE_DIR", dir.path().join("cache"))
        .output()
        .unwrap();
    let log = text(&o);
    assert!(o.status.success(), "{log}");
    // Each chunk ran as one task with its frame range.
    for chunk in [
        "`sheen` frames 0-1",
        "`sheen` frames 2-3",
        "`sheen` frames 4-4",
        "`textured_normal` frames 1-2",
        "`textured_normal` frames 3-4",
    ] {
        assert!(log.contains(chunk), "no `{chunk}` in:\n{log}");
    }
    assert!(log.contains("all 9 frames complete"), "{log}");
    // The same frames as one process renders them.
    let single = dir.path().join("single");
    let o = lacquer()
        .args(["render", "samples/ext_sheen.glb", "--turntable", "5", "--size", "24x16", "--out"])
        .arg(&single)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    assert_same_frames(&dir.path().join("renders/sheen"), &single, 0..5);
}

#[test]
fn gnu_parallel_runs_every_task_then_verifies() {
    let dir = tempfile::tempdir().unwrap();
    let jobs = plan(dir.path(), "parallel", 3, &["--cpus", "1"]);
    let o = Command::new(jobs.join("parallel.sh")).env("LACQUER_CACHE_DIR", dir.path().join("cache")).output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    assert!(stderr(&o).contains("all 9 frames complete"), "{}", text(&o));
    assert_eq!(entries(&dir.path().join("renders/sheen")).len(), 5);
}

#[test]
fn task_and_verify_refuse_bad_plans_and_indices() {
    let dir = tempfile::tempdir().unwrap();
    let jobs = plan(dir.path(), "slurm", 2, &[]);
    let plan_path = jobs.join("plan.json");
    let farm = |args: &[&str], envs: &[(&str, &str)]| {
        let mut c = lacquer();
        c.args(["farm"])
            .args(args)
            .env_remove("SLURM_ARRAY_TASK_ID")
            .env_remove("JOB_COMPLETION_INDEX")
            .env_remove("PARALLEL_SEQ");
        for (k, v) in envs {
            c.env(k, v);
        }
        c.output().unwrap()
    };
    let p = plan_path.to_str().unwrap();

    // Out of range, from the command line or the engine: exit 64 naming the range.
    let o = farm(&["task", p, "5"], &[]);
    assert_eq!(o.status.code(), Some(64), "{}", text(&o));
    assert!(stderr(&o).contains("task index 5 (from the command line) is outside the plan's tasks 0-4"), "{}", text(&o));
    let o = farm(&["task", p], &[("PARALLEL_SEQ", "7")]);
    assert_eq!(o.status.code(), Some(64), "{}", text(&o));
    assert!(stderr(&o).contains("task index 6 (from PARALLEL_SEQ) is outside the plan's tasks 0-4"), "{}", text(&o));
    let o = farm(&["task", p], &[]);
    assert_eq!(o.status.code(), Some(64), "{}", text(&o));
    assert!(stderr(&o).contains("no task index"), "{}", text(&o));

    // Nothing rendered yet: verify lists every frame and the resubmit command.
    let o = farm(&["verify", p, "--json"], &[]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    let v = json_stdout(&o);
    assert_eq!((v["frames"].as_u64(), v["missing"].as_u64()), (Some(9), Some(9)), "{v:#}");

    // The engine's index: PARALLEL_SEQ counts from 1, SLURM_ARRAY_TASK_ID from 0; lavapipe's
    // threads follow SLURM_CPUS_PER_TASK.
    let o = farm(&["task", p], &[("PARALLEL_SEQ", "2")]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    assert!(stderr(&o).contains("task 1 (from PARALLEL_SEQ): `sheen` frames 2-3"), "{}", text(&o));
    let o = farm(&["task", p], &[("SLURM_ARRAY_TASK_ID", "4"), ("SLURM_CPUS_PER_TASK", "1")]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let log = stderr(&o);
    assert!(log.contains("task 4 (from SLURM_ARRAY_TASK_ID): `textured_normal` frames 3-4"), "{log}");
    assert!(log.contains("lavapipe threads: 1 (from SLURM_CPUS_PER_TASK)"), "{log}");
    let o = farm(&["verify", p, "--json"], &[]);
    let v = json_stdout(&o);
    assert_eq!(v["tasks_to_rerun"], serde_json::json!([0, 2, 3]), "{v:#}");
    assert_eq!(
        v["resubmit"].as_str().unwrap(),
        format!("sbatch --array=0,2,3 {}", jobs.canonicalize().unwrap().join("job.sbatch").display())
    );
    let o = farm(&["task", p, "--job", "sheen", "--frames", "9-9"], &[]);
    assert_eq!(o.status.code(), Some(64), "{}", text(&o));

    // Overlapping and gapped plans: refused by both, naming the tasks (exit 3).
    let good = std::fs::read_to_string(&plan_path).unwrap();
    let mut broken: serde_json::Value = serde_json::from_str(&good).unwrap();
    broken["tasks"][1]["parts"][0]["first"] = serde_json::json!(1);
    std::fs::write(&plan_path, serde_json::to_string(&broken).unwrap()).unwrap();
    for args in [&["task", p, "0"][..], &["verify", p]] {
        let o = farm(args, &[]);
        assert_eq!(o.status.code(), Some(3), "{}", text(&o));
        assert!(stderr(&o).contains("tasks 0 and 1 overlap: both render frame 1 of `sheen`"), "{}", text(&o));
    }
    broken["tasks"][1]["parts"][0]["first"] = serde_json::json!(3);
    std::fs::write(&plan_path, serde_json::to_string(&broken).unwrap()).unwrap();
    for args in [&["task", p, "0"][..], &["verify", p]] {
        let o = farm(args, &[]);
        assert_eq!(o.status.code(), Some(3), "{}", text(&o));
        assert!(stderr(&o).contains("frames 2 of `sheen` are in no task"), "{}", text(&o));
    }
    std::fs::write(&plan_path, "{ not json").unwrap();
    let o = farm(&["verify", p], &[]);
    assert_eq!(o.status.code(), Some(3), "{}", text(&o));
    assert!(stderr(&o).contains("not a farm plan"), "{}", text(&o));
}

#[test]
fn farm_schema_prints_the_checked_in_file() {
    let o = lacquer().args(["farm", "schema"]).output().unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    assert_eq!(
        String::from_utf8(o.stdout).unwrap(),
        std::fs::read_to_string(root().join("schemas/lacquer-farm-plan.schema.json")).unwrap()
    );
}

/// A plan's `gpu_timeout` passes the same check as `--gpu-timeout`: a value the flag would
/// refuse is exit 64 naming the key, before anything renders.
#[test]
fn a_plans_gpu_timeout_is_checked_like_the_flag() {
    let dir = tempfile::tempdir().unwrap();
    let jobs = plan(dir.path(), "slurm", 2, &[]);
    let plan_path = jobs.join("plan.json");
    let mut p = read_plan(&jobs);
    p["jobs"][0]["render"]["gpu_timeout"] = serde_json::json!(-1.0);
    std::fs::write(&plan_path, serde_json::to_string(&p).unwrap()).unwrap();
    let o = lacquer().args(["farm", "task"]).arg(&plan_path).arg("0").env_remove("SLURM_ARRAY_TASK_ID").output().unwrap();
    assert_eq!(o.status.code(), Some(64), "{}", text(&o));
    assert!(stderr(&o).contains("gpu_timeout: `-1` is not a number of seconds above 0"), "{}", text(&o));
    assert!(entries(&dir.path().join("renders/sheen")).is_empty());
}

/// A plan's `max_lights` passes the same check as `--max-lights`: 17 (over the shader's
/// light array) is exit 64 naming the key and the bound, before anything renders.
#[test]
fn a_plans_max_lights_is_checked_like_the_flag() {
    let dir = tempfile::tempdir().unwrap();
    let jobs = plan(dir.path(), "slurm", 2, &[]);
    let plan_path = jobs.join("plan.json");
    let mut p = read_plan(&jobs);
    p["jobs"][0]["input"]["max_lights"] = serde_json::json!(17);
    std::fs::write(&plan_path, serde_json::to_string(&p).unwrap()).unwrap();
    let o = lacquer().args(["farm", "task"]).arg(&plan_path).arg("0").env_remove("SLURM_ARRAY_TASK_ID").output().unwrap();
    assert_eq!(o.status.code(), Some(64), "{}", text(&o));
    assert!(stderr(&o).contains("max_lights: \"17\" is not a number of lights from 1 to 16"), "{}", text(&o));
    assert!(entries(&dir.path().join("renders/sheen")).is_empty());
}

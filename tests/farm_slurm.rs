//! Slurm end to end: a private single-node cluster (scripts/slurm-cluster: its own munge
//! key and socket, state and logs under a temporary folder, no systemd), a plan of two
//! samples submitted as a job array with a dependent verify job, the frames compared
//! with a single-process render pixel for pixel; then a frame deleted, found by `farm
//! verify`, and repaired by the resubmit command it prints. Every daemon is stopped by
//! its PID at the end, also when the test fails, and none is left (checked).

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

use common::*;

/// A running cluster; dropping it stops every daemon (also on a failed assertion).
struct Cluster {
    dir: PathBuf,
    conf: PathBuf,
}

impl Cluster {
    fn start(dir: &Path) -> Cluster {
        let o = Command::new(root().join("scripts/slurm-cluster")).arg("start").arg(dir).output().unwrap();
        assert!(o.status.success(), "the cluster did not start: {}", text(&o));
        Cluster { dir: dir.to_path_buf(), conf: dir.join("slurm.conf") }
    }

    fn pids(&self) -> Vec<u32> {
        ["munged", "slurmctld", "slurmd"]
            .iter()
            .filter_map(|d| std::fs::read_to_string(self.dir.join(format!("{d}.pid"))).ok())
            .filter_map(|p| p.trim().parse().ok())
            .collect()
    }

    fn command(&self, program: impl AsRef<std::ffi::OsStr>) -> Command {
        let mut c = Command::new(program);
        c.env("SLURM_CONF", &self.conf).current_dir(root());
        c
    }

    /// Runs a shell command line (as a user pastes it) against this cluster.
    fn shell(&self, line: &str) -> Output {
        self.command("sh").arg("-c").arg(line).output().unwrap()
    }

    /// Waits until none of `jobs` is queued or running.
    fn wait(&self, jobs: &[&str]) {
        let start = Instant::now();
        loop {
            let o = self.command("squeue").args(["-h", "-o", "%i", "-j", &jobs.join(",")]).output().unwrap();
            if o.status.success() && o.stdout.iter().all(u8::is_ascii_whitespace) {
                return;
            }
            let log = std::fs::read_to_string(self.dir.join("log/slurmctld.log")).unwrap_or_default();
            assert!(start.elapsed() < Duration::from_secs(180), "jobs {jobs:?} still queued after 180 s: {}\n{log}", text(&o));
            std::thread::sleep(Duration::from_millis(200));
        }
    }

    /// Every state `scontrol show job` gives for `job` (one per array task).
    fn states(&self, job: &str) -> Vec<String> {
        let o = self.command("scontrol").args(["show", "job", job]).output().unwrap();
        assert!(o.status.success(), "{}", text(&o));
        String::from_utf8_lossy(&o.stdout)
            .split_whitespace()
            .filter_map(|w| w.strip_prefix("JobState="))
            .map(str::to_string)
            .collect()
    }
}

impl Drop for Cluster {
    fn drop(&mut self) {
        let _ = Command::new(root().join("scripts/slurm-cluster")).arg("stop").arg(&self.dir).status();
    }
}

fn alive(pid: u32) -> bool {
    Path::new(&format!("/proc/{pid}")).exists()
}

#[test]
fn slurm_renders_a_plan_as_a_job_array_verifies_it_and_repairs_a_deleted_frame() {
    let work = tempfile::tempdir().unwrap();
    let cluster = Cluster::start(&work.path().join("slurm"));
    let daemons = cluster.pids();
    assert_eq!(daemons.len(), 3, "{daemons:?}");

    let m = work.path().join("turntables.toml");
    std::fs::write(
        &m,
        format!(
            "out = \"renders/{{name}}\"\n[defaults]\nturntable = 4\nsize = \"32x24\"\n\n[[asset]]\npath = \"{r}/samples/ext_sheen.glb\"\nname = \"sheen\"\n\n[[asset]]\npath = \"{r}/samples/ext_volume.glb\"\nname = \"volume\"\n",
            r = root().display()
        ),
    )
    .unwrap();
    let jobs = work.path().join("jobs");
    let o = lacquer()
        .args(["farm", "plan"])
        .arg(&m)
        .args(["--engine", "slurm", "--chunk", "2", "--cpus", "1", "--out"])
        .arg(&jobs)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));

    // The array of 4 tasks and the verify job after it.
    let cache = work.path().join("cache");
    let o = cluster.command(jobs.join("submit.sh")).env("LACQUER_CACHE_DIR", &cache).output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let ids: Vec<String> = String::from_utf8_lossy(&o.stdout).split_whitespace().map(str::to_string).collect();
    assert_eq!(ids.len(), 2, "{}", text(&o));
    let (array, verify) = (ids[0].as_str(), ids[1].as_str());
    cluster.wait(&[array, verify]);
    assert_eq!(
        cluster.states(array),
        vec!["COMPLETED"; 4],
        "{}",
        std::fs::read_to_string(jobs.join("logs/task-0.log")).unwrap_or_default()
    );
    assert_eq!(cluster.states(verify), vec!["COMPLETED"]);
    let verify_log = std::fs::read_to_string(jobs.join("logs/verify.log")).unwrap();
    assert!(verify_log.contains("all 8 frames complete"), "{verify_log}");
    let task_log = std::fs::read_to_string(jobs.join("logs/task-3.log")).unwrap();
    assert!(task_log.contains("lavapipe threads: 1 (from SLURM_CPUS_PER_TASK)"), "{task_log}");
    assert!(task_log.contains("task 3 (from SLURM_ARRAY_TASK_ID): `volume` frames 2-3"), "{task_log}");

    // Pixel for pixel what one process renders.
    for (name, asset) in [("sheen", "samples/ext_sheen.glb"), ("volume", "samples/ext_volume.glb")] {
        let single = work.path().join("single").join(name);
        let o =
            lacquer().args(["render", asset, "--turntable", "4", "--size", "32x24", "--out"]).arg(&single).output().unwrap();
        assert_eq!(o.status.code(), Some(0), "{}", text(&o));
        assert_same_frames(&work.path().join("renders").join(name), &single, 0..4);
    }

    // A lost frame: verify finds it and prints the command that renders only its task.
    let lost = work.path().join("renders/volume").join(frame_name(1));
    std::fs::remove_file(&lost).unwrap();
    let plan = jobs.join("plan.json");
    let o = lacquer().args(["farm", "verify"]).arg(&plan).output().unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(stderr(&o).contains("volume: 1 of 4 frames missing: 1"), "{}", text(&o));
    let resubmit = String::from_utf8_lossy(&o.stdout).trim().to_string();
    assert_eq!(resubmit, format!("sbatch --array=2 {}", jobs.canonicalize().unwrap().join("job.sbatch").display()));
    let o = cluster.shell(&format!(
        "LACQUER_CACHE_DIR='{}' {}",
        cache.display(),
        resubmit.replacen("sbatch ", "sbatch --parsable ", 1)
    ));
    assert!(o.status.success(), "{}", text(&o));
    let again = String::from_utf8_lossy(&o.stdout).trim().to_string();
    cluster.wait(&[&again]);
    assert_eq!(cluster.states(&again), vec!["COMPLETED"]);
    let o = lacquer().args(["farm", "verify"]).arg(&plan).output().unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    assert_same_frames(&work.path().join("renders/volume"), &work.path().join("single/volume"), 0..4);
    let log = std::fs::read_to_string(jobs.join("logs/task-2.log")).unwrap();
    assert!(log.contains("volume: 1 frames rendered, 1 already complete"), "{log}");

    // Nothing left behind: no daemon, no job, and the folder goes with `work`.
    drop(cluster);
    let left: Vec<u32> = daemons.into_iter().filter(|&p| alive(p)).collect();
    assert!(left.is_empty(), "daemons still running: {left:?}");
    let o = Command::new("pgrep").arg("-f").arg(work.path()).output().unwrap();
    assert!(o.stdout.is_empty(), "processes still using {}: {}", work.path().display(), text(&o));
}

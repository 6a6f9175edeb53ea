//! The farm plan (`JOBDIR/plan.json`): every turntable of a manifest and the tasks that
//! render it, each one job's contiguous frame range, chunked and clamped to its
//! turntable. A plain data type with a checked-in JSON Schema
//! (`schemas/lacquer-farm-plan.schema.json`, drift-tested); every engine's job file is
//! written from it, and `farm task` and `farm verify` read it.

use std::path::{Path, PathBuf};

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::batch::Job;
use crate::error::CliError;

/// The plan format's version; a plan of another version is refused.
pub const PLAN_VERSION: u32 = 1;

/// Where the plan's JSON Schema is checked in, relative to the repository root.
#[cfg(test)]
pub const SCHEMA_FILE: &str = "schemas/lacquer-farm-plan.schema.json";

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, JsonSchema, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Engine {
    /// Slurm: a job array (`sbatch`), a dependent verify job.
    Slurm,
    /// Open Job Description (AWS Deadline Cloud): a job template, one step per turntable
    /// chunked by frame range (TASK_CHUNKING), a verify step after them.
    Openjd,
    /// Deadline 10: job and plugin info files (CommandLine plugin) per turntable.
    Deadline,
    /// Kubernetes: an Indexed Job.
    K8s,
    /// GNU parallel on one machine.
    Parallel,
}

/// One task: a contiguous frame range of each of one or more jobs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Task {
    /// The task's index: its place in `tasks`, the engine's array index.
    pub index: usize,
    /// What it renders, in order: one part, unless the plan packs turntables.
    pub parts: Vec<Part>,
}

/// Frames `first..=last` of one job.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Part {
    /// The job's `name`.
    pub job: String,
    pub first: u32,
    pub last: u32,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Plan {
    /// PLAN_VERSION.
    pub version: u32,
    /// The manifest the plan was made from.
    pub manifest: PathBuf,
    /// The lacquer executable every task runs.
    pub lacquer: PathBuf,
    pub engine: Engine,
    /// Frames per task; a turntable's last task may have fewer (unless `pack`).
    pub chunk: u32,
    /// Tasks run `chunk` frames of the turntables one after the other, crossing from one
    /// turntable to the next; otherwise each task is one turntable's chunk, clamped to it.
    pub pack: bool,
    /// CPUs each task asks the engine for (lavapipe's threads).
    pub cpus: u32,
    /// The folder of the plan, the engine's job files and the logs.
    pub job_dir: PathBuf,
    pub jobs: Vec<Job>,
    pub tasks: Vec<Task>,
}

impl Plan {
    /// Tasks of `chunk` frames over each job's selected frames, in job order; `pack`:
    /// over all the jobs' frames one after the other.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        manifest: PathBuf,
        lacquer: PathBuf,
        engine: Engine,
        chunk: u32,
        pack: bool,
        cpus: u32,
        job_dir: PathBuf,
        jobs: Vec<Job>,
    ) -> Result<Plan, CliError> {
        let chunk_len = chunk.max(1) as usize;
        let mut tasks: Vec<Task> = Vec::new();
        let mut current: Vec<Part> = Vec::new();
        let mut count = 0;
        for job in &jobs {
            for n in job.frames()? {
                match current.last_mut() {
                    Some(p) if p.job == job.name && p.last + 1 == n => p.last = n,
                    _ => current.push(Part { job: job.name.clone(), first: n, last: n }),
                }
                count += 1;
                if count == chunk_len {
                    tasks.push(Task { index: tasks.len(), parts: std::mem::take(&mut current) });
                    count = 0;
                }
            }
            if !pack && !current.is_empty() {
                tasks.push(Task { index: tasks.len(), parts: std::mem::take(&mut current) });
                count = 0;
            }
        }
        if !current.is_empty() {
            tasks.push(Task { index: tasks.len(), parts: current });
        }
        Ok(Plan { version: PLAN_VERSION, manifest, lacquer, engine, chunk, pack, cpus, job_dir, jobs, tasks })
    }

    /// Every part of every task, with its task's index.
    pub fn parts(&self) -> impl Iterator<Item = (usize, &Part)> {
        self.tasks.iter().flat_map(|t| t.parts.iter().map(move |p| (t.index, p)))
    }

    pub fn job(&self, name: &str) -> Option<&Job> {
        self.jobs.iter().find(|j| j.name == name)
    }

    /// The tasks' consistency: versions, indices in order, every task of a known job and
    /// within its frames, and each job's frames covered by its tasks exactly once (no
    /// overlap, no gap).
    pub fn check(&self) -> Result<(), String> {
        if self.version != PLAN_VERSION {
            return Err(format!("plan version {} (this lacquer reads version {PLAN_VERSION}): plan it again", self.version));
        }
        crate::batch::check_distinct(&self.jobs)?;
        for (i, t) in self.tasks.iter().enumerate() {
            if t.index != i {
                return Err(format!("task {i} says it is task {}", t.index));
            }
            if t.parts.is_empty() {
                return Err(format!("task {i} renders nothing"));
            }
            for p in &t.parts {
                if self.job(&p.job).is_none() {
                    return Err(format!("task {i} renders `{}`, which is not among the plan's jobs", p.job));
                }
                if p.first > p.last {
                    return Err(format!("task {i}: frame {} is after {}", p.first, p.last));
                }
            }
        }
        for job in &self.jobs {
            let selected = job.render.frame_numbers().map_err(|e| format!("job `{}`: {e}", job.name))?;
            let mut owner: std::collections::HashMap<u32, usize> = Default::default();
            for (index, p) in self.parts().filter(|(_, p)| p.job == job.name) {
                if !selected.contains(&p.first) || !selected.contains(&p.last) {
                    return Err(format!(
                        "task {index}: frames {}-{} leave `{}`'s frames {}-{}",
                        p.first,
                        p.last,
                        job.name,
                        selected.start(),
                        selected.end()
                    ));
                }
                for n in p.first..=p.last {
                    if let Some(other) = owner.insert(n, index) {
                        return Err(format!("tasks {other} and {index} overlap: both render frame {n} of `{}`", job.name));
                    }
                }
            }
            let gaps: Vec<u32> = selected.filter(|n| !owner.contains_key(n)).collect();
            if !gaps.is_empty() {
                return Err(format!("frames {} of `{}` are in no task", crate::batch::ranges_text(&gaps), job.name));
            }
        }
        Ok(())
    }
}

/// Reads and checks a plan; every problem names the file (bad input, exit 3).
pub fn load(path: &Path) -> Result<Plan, CliError> {
    let bad = |m: String| CliError::Input(format!("{}: {m}", path.display()));
    let text = std::fs::read_to_string(path).map_err(|e| bad(format!("cannot read the plan: {e}")))?;
    let plan: Plan = serde_json::from_str(&text).map_err(|e| bad(format!("not a farm plan: {e}")))?;
    plan.check().map_err(bad)?;
    Ok(plan)
}

/// The JSON Schema of the plan, as the checked-in file holds it.
pub fn schema_text() -> String {
    let schema = schemars::schema_for!(Plan);
    let mut s = serde_json::to_string_pretty(&schema).expect("a schema is plain JSON");
    s.push('\n');
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render_cmd::{FrameRange, RenderArgs};
    use crate::InputArgs;

    fn job(name: &str, turntable: u32, frames: Option<(u32, u32)>) -> Job {
        let render =
            RenderArgs { turntable, frames: frames.map(|(first, last)| FrameRange { first, last }), ..Default::default() };
        Job { name: name.into(), asset: None, out: PathBuf::from("out").join(name), render, input: InputArgs::default() }
    }

    fn plan_of(jobs: Vec<Job>, chunk: u32, pack: bool) -> Plan {
        Plan::new("m.toml".into(), "lacquer".into(), Engine::Slurm, chunk, pack, 2, "jobs".into(), jobs).unwrap()
    }

    fn plan(jobs: Vec<Job>, chunk: u32) -> Plan {
        plan_of(jobs, chunk, false)
    }

    fn ranges(p: &Plan) -> Vec<Vec<(&str, u32, u32)>> {
        p.tasks.iter().map(|t| t.parts.iter().map(|q| (q.job.as_str(), q.first, q.last)).collect()).collect()
    }

    #[test]
    fn chunks_are_clamped_to_each_turntable_unless_packed() {
        let p = plan(vec![job("a", 10, None), job("b", 36, Some((30, 35)))], 4);
        assert_eq!(
            ranges(&p),
            vec![vec![("a", 0, 3)], vec![("a", 4, 7)], vec![("a", 8, 9)], vec![("b", 30, 33)], vec![("b", 34, 35)]]
        );
        assert!(p.tasks.iter().enumerate().all(|(i, t)| t.index == i));
        p.check().unwrap();
        let p = plan_of(vec![job("a", 10, None), job("b", 36, Some((30, 35))), job("c", 2, None)], 8, true);
        assert_eq!(ranges(&p), vec![vec![("a", 0, 7)], vec![("a", 8, 9), ("b", 30, 35)], vec![("c", 0, 1)]]);
        p.check().unwrap();
    }

    #[test]
    fn overlaps_gaps_and_strays_are_refused() {
        let mut p = plan(vec![job("a", 10, None)], 4);
        p.tasks[1].parts[0].last = 8;
        assert!(p.check().unwrap_err().contains("tasks 1 and 2 overlap: both render frame 8"), "{:?}", p.check());
        p.tasks[1].parts[0].last = 6;
        assert!(p.check().unwrap_err().contains("frames 7 of `a` are in no task"), "{:?}", p.check());
        let mut p = plan(vec![job("a", 10, None)], 4);
        p.tasks[2].parts[0].last = 10;
        assert!(p.check().unwrap_err().contains("task 2: frames 8-10 leave `a`'s frames 0-9"), "{:?}", p.check());
        let mut p = plan(vec![job("a", 10, None)], 4);
        p.tasks[0].parts[0].job = "z".into();
        assert!(p.check().unwrap_err().contains("not among the plan's jobs"));
        let mut p = plan(vec![job("a", 10, None)], 4);
        p.tasks.swap(0, 1);
        assert!(p.check().unwrap_err().contains("task 0 says it is task 1"));
        let mut p = plan(vec![job("a", 10, None)], 4);
        p.version = 99;
        assert!(p.check().unwrap_err().contains("plan version 99"));
    }

    #[test]
    fn checked_in_schema_matches_the_types() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(SCHEMA_FILE);
        let checked_in = std::fs::read_to_string(&path).unwrap_or_default();
        assert!(
            checked_in == schema_text(),
            "{} is out of date with the plan's types: run `lacquer farm schema > {SCHEMA_FILE}`",
            path.display()
        );
    }

    #[test]
    fn a_plan_validates_against_its_schema() {
        let schema: serde_json::Value = serde_json::from_str(&schema_text()).unwrap();
        let validator = jsonschema::validator_for(&schema).unwrap();
        let doc = serde_json::to_value(plan(vec![job("a", 10, Some((2, 9)))], 4)).unwrap();
        let errors: Vec<String> = validator.iter_errors(&doc).map(|e| e.to_string()).collect();
        assert!(errors.is_empty(), "{errors:?}");
        let mut broken = doc.clone();
        broken["tasks"][0]["parts"][0]["first"] = serde_json::json!("zero");
        assert!(!validator.is_valid(&broken));
    }
}

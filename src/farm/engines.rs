//! Each engine's own job files, written from the plan, and its commands to submit them and
//! to render only some tasks again. Every task runs `lacquer farm task PLAN` with the
//! index or frame range the engine gives it; the final step or dependent job runs
//! `lacquer farm verify PLAN`.

use std::fmt::Write;

use super::plan::{Engine, Plan, Task};

/// A word for a POSIX shell: as it is when it is safe, else single-quoted.
fn sh(word: &str) -> String {
    if !word.is_empty() && word.chars().all(|c| c.is_ascii_alphanumeric() || "/._-=:,+@%".contains(c)) {
        word.to_string()
    } else {
        format!("'{}'", word.replace('\'', r"'\''"))
    }
}

/// A JSON string, which is also a YAML double-quoted scalar.
fn quoted(s: &str) -> String {
    serde_json::to_string(s).expect("a string serialises")
}

/// The manifest's stem, as a name the engines take (Kubernetes: DNS-1123).
fn job_name(plan: &Plan) -> String {
    let stem = plan.manifest.file_stem().map(|s| s.to_string_lossy().to_ascii_lowercase()).unwrap_or_default();
    let clean: String = stem.chars().map(|c| if c.is_ascii_alphanumeric() { c } else { '-' }).collect();
    let clean = clean.trim_matches('-');
    let name = format!("lacquer-{}", if clean.is_empty() { "turntables" } else { clean });
    name.chars().take(52).collect::<String>().trim_end_matches('-').to_string()
}

fn plan_path(plan: &Plan) -> String {
    plan.job_dir.join("plan.json").display().to_string()
}

fn lacquer(plan: &Plan) -> String {
    plan.lacquer.display().to_string()
}

/// The job files of the plan's engine: (path relative to the job folder, text).
pub fn job_files(plan: &Plan, image: &str) -> Vec<(String, String)> {
    match plan.engine {
        Engine::Slurm => slurm(plan),
        Engine::Openjd => vec![("template.json".into(), openjd(plan))],
        Engine::Deadline => deadline(plan),
        Engine::K8s => vec![("job.yaml".into(), kubernetes(plan, image))],
        Engine::Parallel => vec![("parallel.sh".into(), parallel(plan))],
    }
}

/// How to submit the job files.
pub fn submit_command(plan: &Plan) -> String {
    let dir = plan.job_dir.display().to_string();
    match plan.engine {
        Engine::Slurm => sh(&format!("{dir}/submit.sh")),
        Engine::Openjd => {
            format!(
                "openjd run {}   (Deadline Cloud: deadline bundle submit {})",
                sh(&format!("{dir}/template.json")),
                sh(&dir)
            )
        }
        Engine::Deadline => sh(&format!("{dir}/deadline/submit.sh")),
        Engine::K8s => format!("kubectl apply -f {}", sh(&format!("{dir}/job.yaml"))),
        Engine::Parallel => sh(&format!("{dir}/parallel.sh")),
    }
}

/// The command that renders only `tasks` (indices) again.
pub fn resubmit_command(plan: &Plan, tasks: &[usize]) -> String {
    let dir = plan.job_dir.display().to_string();
    let picked: Vec<&Task> = tasks.iter().filter_map(|&i| plan.tasks.get(i)).collect();
    let indices = tasks.iter().map(|i| i.to_string()).collect::<Vec<_>>().join(",");
    // Per job, its tasks' frame ranges.
    let by_job = || {
        plan.jobs.iter().filter_map(|j| {
            let ranges: Vec<String> = picked
                .iter()
                .flat_map(|t| &t.parts)
                .filter(|p| p.job == j.name)
                .map(|p| format!("{}-{}", p.first, p.last))
                .collect();
            (!ranges.is_empty()).then_some((j.name.as_str(), ranges))
        })
    };
    match plan.engine {
        Engine::Slurm => format!("sbatch --array={indices} {}", sh(&format!("{dir}/job.sbatch"))),
        Engine::Openjd => by_job()
            .map(|(name, ranges)| {
                let tasks: Vec<String> = ranges.iter().map(|r| format!("{{\"Frame\":\"{r}\"}}")).collect();
                format!(
                    "openjd run {} --step {} --tasks {}",
                    sh(&format!("{dir}/template.json")),
                    sh(name),
                    sh(&format!("[{}]", tasks.join(",")))
                )
            })
            .collect::<Vec<_>>()
            .join(" && "),
        Engine::Deadline => by_job()
            .map(|(name, ranges)| {
                format!(
                    "deadlinecommand -SubmitCommandLineJob -executable {} -arguments {} -frames {} -chunksize {} -name {}",
                    sh(&lacquer(plan)),
                    sh(&format!("farm task {} --job {name} --frames <STARTFRAME>-<ENDFRAME>", sh(&plan_path(plan)))),
                    ranges.join(","),
                    plan.chunk,
                    sh(&format!("lacquer turntable {name} (again)"))
                )
            })
            .collect::<Vec<_>>()
            .join(" && "),
        // An Indexed Job runs every index again; complete frames are skipped.
        Engine::K8s => {
            let yaml = sh(&format!("{dir}/job.yaml"));
            format!("kubectl delete --ignore-not-found -f {yaml} && kubectl apply -f {yaml}")
        }
        Engine::Parallel => format!(
            "parallel --jobs {} -q {} farm task {} ::: {}",
            parallel_jobs(plan),
            sh(&lacquer(plan)),
            sh(&plan_path(plan)),
            tasks.iter().map(|i| i.to_string()).collect::<Vec<_>>().join(" ")
        ),
    }
}

fn slurm(plan: &Plan) -> Vec<(String, String)> {
    let (dir, name) = (plan.job_dir.display().to_string(), job_name(plan));
    let last = plan.tasks.len().saturating_sub(1);
    let mut array = String::new();
    writeln!(array, "#!/bin/sh").unwrap();
    writeln!(array, "#SBATCH --job-name={name}").unwrap();
    writeln!(array, "#SBATCH --array=0-{last}").unwrap();
    writeln!(array, "#SBATCH --cpus-per-task={}", plan.cpus).unwrap();
    writeln!(array, "#SBATCH --output={dir}/logs/task-%a.log").unwrap();
    writeln!(array, "#SBATCH --open-mode=append").unwrap();
    writeln!(array, "# One task of the plan per array index: lacquer reads SLURM_ARRAY_TASK_ID, and sizes").unwrap();
    writeln!(array, "# lavapipe's threads from SLURM_CPUS_PER_TASK.").unwrap();
    writeln!(array, "exec {} farm task {}", sh(&lacquer(plan)), sh(&plan_path(plan))).unwrap();
    let mut verify = String::new();
    writeln!(verify, "#!/bin/sh").unwrap();
    writeln!(verify, "#SBATCH --job-name={name}-verify").unwrap();
    writeln!(verify, "#SBATCH --cpus-per-task=1").unwrap();
    writeln!(verify, "#SBATCH --output={dir}/logs/verify.log").unwrap();
    writeln!(verify, "# Every frame of the plan complete and NaN-free; else the missing ones and the resubmit command.")
        .unwrap();
    writeln!(verify, "exec {} farm verify {}", sh(&lacquer(plan)), sh(&plan_path(plan))).unwrap();
    let mut submit = String::new();
    writeln!(submit, "#!/bin/sh").unwrap();
    writeln!(submit, "# Submits the task array, then the verify job after it (whatever the tasks' exit);").unwrap();
    writeln!(submit, "# prints both job IDs. Arguments go to the array's sbatch (e.g. --partition=render).").unwrap();
    writeln!(submit, "set -eu").unwrap();
    writeln!(submit, "array=$(sbatch --parsable \"$@\" {})", sh(&format!("{dir}/job.sbatch"))).unwrap();
    writeln!(
        submit,
        "verify=$(sbatch --parsable --dependency=afterany:\"${{array%%;*}}\" {})",
        sh(&format!("{dir}/verify.sbatch"))
    )
    .unwrap();
    writeln!(submit, "echo \"$array $verify\"").unwrap();
    vec![("job.sbatch".into(), array), ("verify.sbatch".into(), verify), ("submit.sh".into(), submit)]
}

fn openjd(plan: &Plan) -> String {
    use serde_json::json;
    let run = |args: Vec<String>| json!({ "actions": { "onRun": { "command": lacquer(plan), "args": args } } });
    let host = json!({ "amounts": [{ "name": "amount.worker.vcpu", "min": plan.cpus }] });
    let mut steps: Vec<serde_json::Value> = plan
        .jobs
        .iter()
        .map(|j| {
            let selected = j.render.frame_numbers().expect("checked by the plan");
            json!({
                "name": j.name,
                "parameterSpace": { "taskParameterDefinitions": [{
                    "name": "Frame",
                    "type": "CHUNK[INT]",
                    "range": format!("{}-{}", selected.start(), selected.end()),
                    "chunks": { "defaultTaskCount": plan.chunk, "rangeConstraint": "CONTIGUOUS" },
                }]},
                "hostRequirements": host,
                "script": run(vec!["farm".into(), "task".into(), plan_path(plan), "--job".into(), j.name.clone(), "--frames".into(), "{{Task.Param.Frame}}".into()]),
            })
        })
        .collect();
    let verify = if plan.job("verify").is_some() { "verify-frames" } else { "verify" };
    steps.push(json!({
        "name": verify,
        "dependencies": plan.jobs.iter().map(|j| json!({ "dependsOn": j.name })).collect::<Vec<_>>(),
        "script": run(vec!["farm".into(), "verify".into(), plan_path(plan)]),
    }));
    let template = json!({
        "specificationVersion": "jobtemplate-2023-09",
        "extensions": ["TASK_CHUNKING"],
        "name": job_name(plan),
        "steps": steps,
    });
    let mut text = serde_json::to_string_pretty(&template).expect("plain data serialises");
    text.push('\n');
    text
}

fn deadline(plan: &Plan) -> Vec<(String, String)> {
    let batch = job_name(plan);
    let mut files = Vec::new();
    for j in &plan.jobs {
        let selected = j.render.frame_numbers().expect("checked by the plan");
        let job_info = format!(
            "Plugin=CommandLine\nName=lacquer turntable {}\nBatchName={batch}\nFrames={}-{}\nChunkSize={}\nOutputDirectory0={}\n",
            j.name,
            selected.start(),
            selected.end(),
            plan.chunk,
            j.out.display()
        );
        let plugin_info = format!(
            "Executable={}\nArguments=farm task {} --job {} --frames <STARTFRAME>-<ENDFRAME>\nStartupDirectory={}\n",
            lacquer(plan),
            sh(&plan_path(plan)),
            j.name,
            plan.job_dir.display()
        );
        files.push((format!("deadline/{}.job_info.job", j.name), job_info));
        files.push((format!("deadline/{}.plugin_info.job", j.name), plugin_info));
    }
    files.push((
        "deadline/verify.job_info.job".into(),
        format!("Plugin=CommandLine\nName=lacquer verify\nBatchName={batch}\nFrames=0\nChunkSize=1\n"),
    ));
    files.push((
        "deadline/verify.plugin_info.job".into(),
        format!(
            "Executable={}\nArguments=farm verify {}\nStartupDirectory={}\n",
            lacquer(plan),
            sh(&plan_path(plan)),
            plan.job_dir.display()
        ),
    ));
    let d = plan.job_dir.join("deadline").display().to_string();
    let mut submit = String::new();
    writeln!(submit, "#!/bin/sh").unwrap();
    writeln!(submit, "# Submits one Deadline job per turntable, then the verify job depending on them all.").unwrap();
    writeln!(submit, "set -eu").unwrap();
    writeln!(submit, "d={}", sh(&d)).unwrap();
    writeln!(submit, "ids=\"\"").unwrap();
    writeln!(submit, "for job in {}; do", plan.jobs.iter().map(|j| sh(&j.name)).collect::<Vec<_>>().join(" ")).unwrap();
    writeln!(submit, "  id=$(deadlinecommand \"$d/$job.job_info.job\" \"$d/$job.plugin_info.job\" | sed -n 's/^JobID=//p')")
        .unwrap();
    writeln!(submit, "  ids=\"${{ids:+$ids,}}$id\"").unwrap();
    writeln!(submit, "done").unwrap();
    writeln!(
        submit,
        "{{ cat \"$d/verify.job_info.job\"; echo \"JobDependencies=$ids\"; }} > \"$d/verify.submitted.job_info.job\""
    )
    .unwrap();
    writeln!(submit, "deadlinecommand \"$d/verify.submitted.job_info.job\" \"$d/verify.plugin_info.job\"").unwrap();
    files.push(("deadline/submit.sh".into(), submit));
    files
}

fn kubernetes(plan: &Plan, image: &str) -> String {
    let n = plan.tasks.len();
    let command = [lacquer(plan), "farm".into(), "task".into(), plan_path(plan)].map(|w| quoted(&w)).join(", ");
    let cpus = quoted(&plan.cpus.to_string());
    let name = job_name(plan);
    format!(
        "# An Indexed Job: pod i runs task i (lacquer reads JOB_COMPLETION_INDEX and sizes lavapipe's
# threads from the CPU limit). The plan, the assets and the output folders must be mounted
# at the same paths in the pods as on the machine that planned them.
apiVersion: batch/v1
kind: Job
metadata:
  name: {name}
  labels:
    app.kubernetes.io/name: lacquer
spec:
  completionMode: Indexed
  completions: {n}
  parallelism: {n}
  backoffLimitPerIndex: 2
  maxFailedIndexes: {n}
  template:
    metadata:
      labels:
        app.kubernetes.io/name: lacquer
    spec:
      restartPolicy: Never
      containers:
        - name: lacquer
          image: {image}
          command: [{command}]
          resources:
            requests:
              cpu: {cpus}
            limits:
              cpu: {cpus}
",
        image = quoted(image)
    )
}

/// How many tasks GNU parallel runs at once: the machine's CPUs over each task's.
fn parallel_jobs(plan: &Plan) -> String {
    format!("$(( $(nproc) / {c} > 0 ? $(nproc) / {c} : 1 ))", c = plan.cpus)
}

fn parallel(plan: &Plan) -> String {
    let mut s = String::new();
    writeln!(s, "#!/bin/sh").unwrap();
    writeln!(s, "# Every task of the plan on this machine with GNU parallel (PARALLEL_SEQ, 1-based, picks").unwrap();
    writeln!(s, "# the task), as many at once as the machine has CPUs for, {} each; then the verification.", plan.cpus)
        .unwrap();
    writeln!(
        s,
        "parallel --jobs {} --halt never --joblog {} -N0 -q {} farm task {} ::: $(seq 1 {})",
        parallel_jobs(plan),
        sh(&format!("{}/logs/parallel.joblog", plan.job_dir.display())),
        sh(&lacquer(plan)),
        sh(&plan_path(plan)),
        plan.tasks.len()
    )
    .unwrap();
    writeln!(s, "exec {} farm verify {}", sh(&lacquer(plan)), sh(&plan_path(plan))).unwrap();
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shell_words_are_quoted_only_when_needed() {
        assert_eq!(sh("/opt/lacquer"), "/opt/lacquer");
        assert_eq!(sh("a b"), "'a b'");
        assert_eq!(sh("it's"), r"'it'\''s'");
        assert_eq!(sh(""), "''");
    }
}

#!/bin/sh
# Submits one Deadline job per turntable, then the verify job depending on them all.
set -eu
d=@TMP@/jobs-deadline/deadline
ids=""
for job in sheen textured_normal; do
  id=$(deadlinecommand "$d/$job.job_info.job" "$d/$job.plugin_info.job" | sed -n 's/^JobID=//p')
  ids="${ids:+$ids,}$id"
done
{ cat "$d/verify.job_info.job"; echo "JobDependencies=$ids"; } > "$d/verify.submitted.job_info.job"
deadlinecommand "$d/verify.submitted.job_info.job" "$d/verify.plugin_info.job"

#!/bin/sh
# Submits the task array, then the verify job after it (whatever the tasks' exit);
# prints both job IDs. Arguments go to the array's sbatch (e.g. --partition=render).
set -eu
array=$(sbatch --parsable "$@" @TMP@/jobs-slurm/job.sbatch)
verify=$(sbatch --parsable --dependency=afterany:"${array%%;*}" @TMP@/jobs-slurm/verify.sbatch)
echo "$array $verify"

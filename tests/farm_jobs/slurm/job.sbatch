#!/bin/sh
#SBATCH --job-name=lacquer-turntables
#SBATCH --array=0-4
#SBATCH --cpus-per-task=2
#SBATCH --output=@TMP@/jobs-slurm/logs/task-%a.log
#SBATCH --open-mode=append
# One task of the plan per array index: lacquer reads SLURM_ARRAY_TASK_ID, and sizes
# lavapipe's threads from SLURM_CPUS_PER_TASK.
exec /opt/lacquer/bin/lacquer farm task @TMP@/jobs-slurm/plan.json

#!/bin/sh
#SBATCH --job-name=lacquer-turntables-verify
#SBATCH --cpus-per-task=1
#SBATCH --output=@TMP@/jobs-slurm/logs/verify.log
# Every frame of the plan complete and NaN-free; else the missing ones and the resubmit command.
exec /opt/lacquer/bin/lacquer farm verify @TMP@/jobs-slurm/plan.json

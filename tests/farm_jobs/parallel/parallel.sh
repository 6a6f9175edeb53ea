#!/bin/sh
# Every task of the plan on this machine with GNU parallel (PARALLEL_SEQ, 1-based, picks
# the task), as many at once as the machine has CPUs for, 2 each; then the verification.
parallel --jobs $(( $(nproc) / 2 > 0 ? $(nproc) / 2 : 1 )) --halt never --joblog @TMP@/jobs-parallel/logs/parallel.joblog -N0 -q /opt/lacquer/bin/lacquer farm task @TMP@/jobs-parallel/plan.json ::: $(seq 1 5)
exec /opt/lacquer/bin/lacquer farm verify @TMP@/jobs-parallel/plan.json

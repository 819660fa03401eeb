#!/usr/bin/env bash
# The sweeps' two engines give the same table: the ablation with 3 seeds on a local Ray cluster, then the
# same command on the local engine, on a tiny budget; the two tables must match (the training-time line aside).
# Run from a checkout whose .venv has Ray (make test installs it):  bash tools/same_table_on_ray.sh .
set -euo pipefail
cd "$1"
export RAY_USAGE_STATS_ENABLED=0
B=.venv/bin
test -f ~/.ray/auth_token || $B/ray get-auth-token --generate
$B/ray start --head --node-ip-address 127.0.0.1 --num-cpus 2 --include-dashboard false
trap '$B/ray stop' EXIT
KW="--seeds 3 --iterations 30 --n-train 64 --n-val 32 --data-dir data/abl_demo"
time $B/bodyimage ablate $KW --engine ray --address auto --out runs/abl_ray
time $B/bodyimage ablate $KW --engine local --out runs/abl_local
diff <(grep -v '^Training: ' runs/abl_ray/ablation.md) <(grep -v '^Training: ' runs/abl_local/ablation.md) && echo "SAME TABLE"

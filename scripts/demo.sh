#!/usr/bin/env bash
# The main job on the embedded default: sets up (scripts/setup.sh), shows the bodies, and
# runs one short learning experiment in this process.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
export RAY_USAGE_STATS_ENABLED=0 MUJOCO_GL=${MUJOCO_GL:-egl}
NURSERY=.venv/bin/nursery
echo "== the bodies"
$NURSERY bodies list
echo
echo "== one experiment: the spider, IMC reservoir, Bayesian optimisation, 20 trials of 20 s"
mkdir -p out
$NURSERY run --body spider --controller imc_reservoir --trials 20 --trial-seconds 20 \
  --seed 1 --out out/spider_imc_reservoir.csv

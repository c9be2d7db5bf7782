#!/usr/bin/env bash
# The main job on the embedded default (local Ray, the SQLite file nursery.db here):
# set up, start the service, submit a small grid through its REST API, follow it, run
# the noise retest, show the results, and point at the dashboard. On a terminal the
# service keeps running for the dashboard until Ctrl-C; elsewhere it stops at the end.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
export RAY_USAGE_STATS_ENABLED=0 MUJOCO_GL=${MUJOCO_GL:-egl}
export NURSERY_PORT=${NURSERY_PORT:-8000}
export NURSERY_URL=${NURSERY_URL:-http://127.0.0.1:$NURSERY_PORT}
NURSERY=.venv/bin/nursery

echo "== the bodies"
$NURSERY bodies list

echo "== starting the service on $NURSERY_URL (log: nursery-serve.log)"
$NURSERY serve > nursery-serve.log 2>&1 &
SERVER=$!
trap 'kill $SERVER 2>/dev/null; wait $SERVER 2>/dev/null || true' EXIT
for _ in $(seq 1 120); do
  if .venv/bin/python -c "import httpx,sys; httpx.get('$NURSERY_URL/health').raise_for_status()" \
      2>/dev/null; then break; fi
  if ! kill -0 $SERVER 2>/dev/null; then cat nursery-serve.log; exit 1; fi
  sleep 1
done

echo "== submitting examples/small_grid.yaml (30 trials: 10 Latin-hypercube samples, then 20 BO steps)"
GRID=$($NURSERY submit examples/small_grid.yaml | tee /dev/stderr | sed -E 's/^grid ([0-9]+):.*/\1/')
$NURSERY status "$GRID" --watch --interval 5 | tail -n 9

echo "== the noise retest (sigma 0.05): open loop against the IMC reservoir"
$NURSERY retest "$GRID" --sigma 0.05 > /dev/null
mkdir -p out
$NURSERY report "$GRID" --out out/small_grid_report.md
sed -n '/### End value per body/,/### Per-body/p' out/small_grid_report.md | grep -v '^### Per-body'

echo
echo "Dashboard: $NURSERY_URL/  (grid $GRID: $NURSERY_URL/#/grids/$GRID)"
if [ -t 0 ]; then
  echo "The service keeps running for the dashboard; press Ctrl-C to stop it."
  wait $SERVER
fi

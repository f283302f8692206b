#!/usr/bin/env bash
# Sets up .venv (idempotent) and flies the paper's Fig. 7 mission (or the scenario given), writing
# the report to ./out: metrics.json, plots, tlogs/. Extra arguments go to `airship-swarm run`.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
exec .venv/bin/airship-swarm run "$@"

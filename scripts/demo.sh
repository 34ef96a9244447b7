#!/usr/bin/env bash
# Sets everything up (packages, build) and runs the main job: limoe_train demo.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install_deps.sh
BUILD_TARGETS="limoe_train ${BUILD_TARGETS:-}" bash scripts/build.sh   # the demo needs the tool only
exec "${BUILD_DIR:-build}/tools/limoe_train" demo --out "${DEMO_OUT:-work_dirs/demo}" "$@"

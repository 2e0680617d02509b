#!/usr/bin/env bash
# `make demo`: simulated flights of the whole stack (native firmware + daemon + simulator in
# lockstep). Identification flights with random arm excitation come first, then every
# compensation method flies the default scenarios on the same seeds; the table goes to the
# terminal, compare.json and the error-over-time figures to out/. The flight controller is the
# px4 profile (PX4 v1.15 defaults, docs/autopilots.md); the stiff profile (the simulator's first
# controller) follows as a comparison block in out/stiff/.
set -euo pipefail
cd "$(dirname "$0")/.."
mkdir -p out
echo "== uavarm demo (profile px4): identification flights, then none / thesis / mirrored / feedforward / oracle"
.venv/bin/uavarm compare --profile px4 --out out
echo "== comparison block: the same on the stiff profile"
.venv/bin/uavarm compare --profile stiff --out out/stiff
echo "== figures and compare.json in out/ (px4) and out/stiff/"
ls out

#!/usr/bin/env bash
# One prepared GPU run: the sim-to-real experiment with the published UNet1 in every arm
# (real-only and synthetic→real at 5 % and 25 % real, one seed, the default 7,200-sample budget per
# arm), capped so that it fits a lent device's 10 minutes, then the report of the finished arms
# (rerun the same command on a later lease to go on). For the `run` tool, e.g. with the synthetic
# dataset carried along (`carry: ["data/sim"]`, it must be under 64 MiB):
#   bash scripts/setup.sh && bash scripts/gpu_unet1.sh data/sim runs/gpu_unet1 7
# Nothing here needs a GPU to be correct: on a CPU it is the same command, only slower.
set -euo pipefail
cd "$(dirname "$0")/.."
SYNTHETIC="${1:-data/sim}"
OUT="${2:-runs/gpu_unet1}"
MINUTES="${3:-7}"
if [ ! -d "$SYNTHETIC/radar" ]; then
    echo "gpu_unet1.sh: no synthetic dataset at $SYNTHETIC (make one: radarsim generate --out $SYNTHETIC" \
         "--trajectories 6 --frames 200 --seed 1)" >&2
    exit 2
fi
nvidia-smi --query-gpu=name,memory.total --format=csv,noheader || true
.venv/bin/radarhd sim2real --model unet1 --synthetic "office=$SYNTHETIC" --seeds 0 --convergence-factor 0 \
    --session-minutes "$MINUTES" --workers 4 --out "$OUT"

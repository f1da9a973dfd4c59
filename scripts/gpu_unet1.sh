#!/usr/bin/env bash
# One prepared GPU run (issue 15): the published UNet1 trained from scratch on the real training
# set for a sample budget, capped at 7 minutes, then scored on every 10th real test frame beside
# the original model and CFAR. For a lent device machine (`run` tool), e.g.:
#   bash scripts/setup.sh && bash scripts/gpu_unet1.sh runs/gpu_unet1 60000
# Budget: ~9 minutes of device time in all (set-up excluded). Nothing here needs a GPU to be
# correct: on a CPU it is the same commands, only slower.
set -euo pipefail
cd "$(dirname "$0")/.."
OUT="${1:-runs/gpu_unet1}"
SAMPLES="${2:-60000}"
SHARED="${RADARHD_SHARED:-../shared}/data/radarhd_dataset5"
.venv/bin/radarhd train --data "$SHARED/train" --val-trajs 119 --model unet1 --lr 1e-3 --batch-size 6 \
    --max-samples "$SAMPLES" --max-minutes 7 --epochs 1000 --out "$OUT"
.venv/bin/radarhd predict --ckpt "$OUT/last.pt" --data "$SHARED/test" --every 10 --out "$OUT/pred" --overwrite
.venv/bin/radarhd eval --data "$SHARED/test" --pred "unet1_gpu=$OUT/pred" \
    --pred "original=${RADARHD_SHARED:-../shared}/data/radarhd_original_pred" --thresholds 1..8 --every 10 \
    --json "$OUT/eval.json"

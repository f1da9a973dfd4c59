#!/usr/bin/env bash
# The synthesis on the oldest and the newest finufft that pyproject.toml allows, side by side:
#   bash scripts/check_finufft_range.sh [OLDEST] [NEWEST]     # default: 2.2.0 and the newest below 3
# Each release goes into runs/finufft-<version> (pip --target, first on PYTHONPATH: the venv's own
# finufft is left alone); the FMCW synthesis tests run under each, then one fixed-seed generate
# with --write-bin each, and the ADC codes and radar images of the two are compared.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=.venv/bin/python
OLDEST="${1:-2.2.0}"
NEWEST="${2:-$("$PY" -m pip index versions finufft 2>/dev/null | sed -n 's/^finufft (\(.*\))$/\1/p')}"
OUT=runs/finufft-check
rm -rf "$OUT"
for version in "$OLDEST" "$NEWEST"; do
  target="runs/finufft-$version"
  [ -d "$target/finufft" ] || "$PY" -m pip install -q --no-deps --target "$target" "finufft==$version"
  echo "== finufft $version: $(PYTHONPATH="$target" "$PY" -c 'import finufft; print(finufft.__file__)')"
  PYTHONPATH="$target" "$PY" -m pytest -q -p no:cacheprovider tests/radarsim/radar/test_synthesis.py
  PYTHONPATH="$target" .venv/bin/radarsim generate --out "$OUT/$version" --trajectories 1 --frames 20 \
    --rays 50000 --seed 7 --write-bin --workers 1 >/dev/null
done
"$PY" - "$OUT/$OLDEST" "$OUT/$NEWEST" <<'EOF'
import sys
from pathlib import Path

import numpy as np
from PIL import Image

old, new = (Path(p) for p in sys.argv[1:])
codes = [np.fromfile(next((p / "raw").glob("*.bin")), dtype=np.int16).astype(np.int32) for p in (old, new)]
delta = np.abs(codes[0] - codes[1])
print(f"ADC codes: {delta.size} values, max |difference| {delta.max()} LSB, {np.mean(delta > 0):.2e} of them differ, "
      f"code rms {codes[0].std():.1f} LSB")
images = sorted((old / "radar").rglob("*.png"))
pixels = [np.abs(np.asarray(Image.open(p), np.int32) - np.asarray(Image.open(new / p.relative_to(old)), np.int32))
          for p in images]
print(f"radar images: {len(images)} frames, max |difference| {max(d.max() for d in pixels)} of 255, "
      f"{np.mean([np.mean(d > 0) for d in pixels]):.2e} of pixels differ")
EOF

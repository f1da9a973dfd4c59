#!/usr/bin/env bash
# The synthesis on the oldest and the newest finufft that pyproject.toml allows, side by side:
#   bash scripts/check_finufft_range.sh [OLDEST] [NEWEST]     # default: 2.2.0 and the newest below 3
# Each release goes into runs/finufft-<version> (pip --target, first on PYTHONPATH: the venv's own
# finufft is left alone). Under each: the FMCW synthesis tests; the noise-free signal of 100k random
# paths (first loop, "single") against a double-precision reference and the stated bound
# Σ|a|·single_error_per_path(N); one fixed-seed generate with --write-bin. Then the two releases'
# signals, ADC codes and radar images are compared.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=.venv/bin/python
OLDEST="${1:-2.2.0}"
NEWEST="${2:-$("$PY" -m pip index versions finufft 2>/dev/null | sed -n 's/^finufft (\(.*\))$/\1/p')}"
OUT=runs/finufft-check
rm -rf "$OUT"
mkdir -p "$OUT"
for version in "$OLDEST" "$NEWEST"; do
  target="runs/finufft-$version"
  [ -d "$target/finufft" ] || "$PY" -m pip install -q --no-deps --target "$target" "finufft==$version"
  echo "== finufft $version: $(PYTHONPATH="$target" "$PY" -c 'import finufft; print(finufft.__file__)')"
  PYTHONPATH="$target" "$PY" -m pytest -q -p no:cacheprovider tests/radarsim/radar/test_synthesis.py
  PYTHONPATH="$target:benchmarks" "$PY" - "$OUT/$version.npz" <<'PYEOF'
import sys

import numpy as np
from bench_fmcw import random_paths

from radarsim.radar.synthesis import ReceiverOptions, Synthesizer, single_error_per_path, single_nufft_eps

options = dict(thermal_noise=False, quantize=False, leakage_db=None)
synth = Synthesizer(options=ReceiverOptions(**options))
paths = random_paths(100_000)
reference = Synthesizer(options=ReceiverOptions(**options, nufft_precision="double")).signal(paths, "first_loop")
signal = synth.signal(paths, "first_loop")
bound = np.abs(synth.path_voltages(paths)).sum() * single_error_per_path(synth.config.adc_samples)
error = np.abs(signal - reference).max()
print(f"single precision at eps {single_nufft_eps(synth.config.adc_samples):.3g}: max |error| {error:.3g} "
      f"= {error / bound:.3f} of the stated bound {bound:.3g} (signal peak {np.abs(reference).max():.3g})")
assert error <= bound
np.savez(sys.argv[1], signal=signal, bound=bound)
PYEOF
  PYTHONPATH="$target" .venv/bin/radarsim generate --out "$OUT/$version" --trajectories 1 --frames 20 \
    --rays 50000 --seed 7 --write-bin --workers 1 >/dev/null
done
"$PY" - "$OUT/$OLDEST" "$OUT/$NEWEST" <<'PYEOF'
import sys
from pathlib import Path

import numpy as np
from PIL import Image

old, new = (Path(p) for p in sys.argv[1:])
a, b = (np.load(f"{p}.npz") for p in (old, new))
delta = np.abs(a["signal"] - b["signal"]).max()
print(f"signals of the two releases: max |difference| {delta:.3g} = {delta / (a['bound'] + b['bound']):.3f} of "
      f"the sum of their bounds")
assert delta <= a["bound"] + b["bound"]
codes = [np.fromfile(next((p / "raw").glob("*.bin")), dtype=np.int16).astype(np.int32) for p in (old, new)]
step = np.abs(codes[0] - codes[1])
print(f"ADC codes: {step.size} values, max |difference| {step.max()} LSB, {np.mean(step > 0):.2e} of them differ, "
      f"code rms {codes[0].std():.1f} LSB")
images = sorted((old / "radar").rglob("*.png"))
pixels = [np.abs(np.asarray(Image.open(p), np.int32) - np.asarray(Image.open(new / p.relative_to(old)), np.int32))
          for p in images]
print(f"radar images: {len(images)} frames, max |difference| {max(d.max() for d in pixels)} of 255, "
      f"{np.mean([np.mean(d > 0) for d in pixels]):.2e} of pixels differ")
PYEOF

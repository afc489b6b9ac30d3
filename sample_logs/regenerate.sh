#!/usr/bin/env bash
# Regenerates the sample recordings: the paper's case 1, loose and normal,
# 2 s of output each (after the configured 1 s run-in), with the default
# acquisition chain and seed. Deterministic: the same binary gives the same
# bytes.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --quiet
for state in loose normal; do
  ./target/release/rotordaq simulate --config "configs/paper_case1_${state}.toml" \
    --duration 2 --out "sample_logs/paper_case1_${state}.mcap" > /dev/null
  echo "sample_logs/paper_case1_${state}.mcap"
done

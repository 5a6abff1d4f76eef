#!/usr/bin/env bash
# Reproduces the three-beam figures and the perturbed-vs-nonlinear table of README.md.
# Usage: scripts/three_beam_report.sh [OUT]   (default out/report; several minutes on 2 cores)
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-out/report}
mkdir -p "$out"
cargo build --release -q
bin=target/release/flexmb
# The paper's example: perturbed (paper's form), controlled and uncontrolled, against nonlinear.
$bin simulate models/three_beam.toml --solution perturbed --compare nonlinear --out "$out/paper" > "$out/paper.txt"
# Both first-order forms, with the torque scaled.
for form in paper free-joint; do
  for s in 0.05 0.2 1 5 20; do
    echo "== --first-order $form --torque-scale $s"
    if timeout 900 $bin simulate models/three_beam.toml --solution perturbed --first-order "$form" \
      --compare nonlinear --torque-scale "$s" --no-compare-control --no-plots \
      --out "$out/$form-$s" > "$out/$form-$s.txt" 2> "$out/$form-$s.err"; then
      sed -n '/perturbed vs nonlinear/,/beam3/p' "$out/$form-$s.txt"
    else
      echo "  run stopped: $(tail -1 "$out/$form-$s.err")"
    fi
  done
done | tee "$out/table.txt"

#!/usr/bin/env bash
# Build cost of a large scene: a planar chain of N (default 10) flexible beams with 5 clamped-free
# functions each, not shipped in models/ (it would slow every build). Writes the model, times its
# generation (flexmb-codegen's `generate` example: the CasADi expansion and the Rust emission,
# no cache) and the release compile of its generated module alone (a scratch crate under
# target/ that includes it, on the worktree's already built dependencies), and prints both.
#
#   scripts/chain_build_cost.sh [N]
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)
n=${1:-10}
name="chain${n}"
work="$root/target/build-cost/$name"
rm -rf "$work"
mkdir -p "$work/models" "$work/src"
model="$work/models/$name.toml"
{
  printf 'name = "%s"\n\n[simulation]\nt_end = 1.0\noutput_step = 0.01\nintegrator = "dop853"\n' "$name"
  for k in $(seq 1 "$n"); do
    printf '\n[[body]]\nname = "beam%d"\nkind = "beam"\n' "$k"
    if [ "$k" -gt 1 ]; then printf 'parent = "beam%d"\nhinge_xi = 1.0\n' $((k - 1)); fi
    printf 'length = 2.0\ndiameter = 0.03\ndensity = 2700.0\nyoungs_modulus = 70e9\n'
    printf 'xi = [0.0, 1.0]\nbending = ["y"]\nshape_functions = ["CF1", "CF2", "CF3", "CF4", "CF5"]\n'
  done
  printf '\n[[torquer]]\nname = "drive"\nbody = "beam1"\nat_xi = 0.0\naxis = [0.0, 0.0, 1.0]\n'
  printf 'profile = { kind = "bang_bang", amplitude = 10.0, switch = 0.5, end = 1.0 }\n'
} > "$model"
cargo build --release -q -p flexmb-codegen --example generate
echo "== generation (CasADi expansion + Rust emission) of $name"
ms() { echo $(($(date +%s%N) / 1000000)); }
start=$(ms)
"$root/target/release/examples/generate" "$model" "$work/src/scene.rs" "models/$name.toml"
gen=$(($(ms) - start))
cat > "$work/Cargo.toml" <<TOML
[package]
name = "build-cost-$name"
version = "0.1.0"
edition = "2021"
[dependencies]
flexmb-runtime = { path = "$root/runtime" }
flexmb-core = { path = "$root/core" }
[workspace]
TOML
cp "$root/Cargo.lock" "$work/Cargo.lock"
cat > "$work/src/lib.rs" <<'RS'
#[allow(clippy::all, clippy::pedantic, unused_variables, unused_mut, non_snake_case)]
pub mod scene {
    include!("scene.rs");
}
RS
echo "== dependencies (already built, not timed)"
(cd "$work" && CARGO_TARGET_DIR="$root/target" cargo build --release -q -p flexmb-runtime)
echo "== release compile of the generated module of $name"
start=$(ms)
(cd "$work" && CARGO_TARGET_DIR="$root/target" cargo build --release -q)
comp=$(($(ms) - start))
lines=$(wc -l < "$work/src/scene.rs")
total=$((gen + comp))
echo "$name: generation $((gen / 1000)).$(((gen % 1000) / 100)) s, compile $((comp / 1000)).$(((comp % 1000) / 100)) s, total $((total / 1000)).$(((total % 1000) / 100)) s ($lines lines of Rust)"
# The issue's limit: generate and compile in under 2 minutes on the 2-core machine.
limit=${FLEXMB_BUILD_COST_LIMIT_S:-120}
if [ "$total" -gt $((limit * 1000)) ]; then
  echo "$name: generation + compile took more than $limit s"
  exit 1
fi

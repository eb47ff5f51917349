#!/usr/bin/env bash
# Builds the npm package twice: pkg/ with simd128 (what we ship: every current browser has wasm SIMD)
# and target/wasm-scalar/pkg/ without it (for the benchmark page's side-by-side, and as a fallback).
# pkg/ then gets the detector model and a package.json that names it (scripts/lib/package-pkg.mjs).
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/env.sh
CARGO_TARGET_DIR="$SIMD_TARGET_DIR" RUSTFLAGS="$SIMD_RUSTFLAGS" \
  wasm-pack --quiet build --release --target web --out-dir pkg --out-name cascade_pose
wasm-pack --quiet build --release --target web --out-dir target/wasm-scalar/pkg --out-name cascade_pose
node scripts/lib/package-pkg.mjs pkg
for d in pkg target/wasm-scalar/pkg; do
  printf 'build-wasm: %-24s %7d bytes wasm, %7d gzipped\n' "$d" "$(stat -c %s "$d/cascade_pose_bg.wasm")" "$(gzip -9c "$d/cascade_pose_bg.wasm" | wc -c)"
done

#!/usr/bin/env bash
# Sets everything up, builds the wasm package and the sample clip, and serves the demo on 127.0.0.1 (PORT, default 8000).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
bash scripts/build-wasm.sh
bash scripts/make-sample.sh
port="${PORT:-8000}"
echo
echo "demo: http://127.0.0.1:$port/www/   (benchmark page: http://127.0.0.1:$port/www/bench.html)"
echo "demo: serving the repository root; Ctrl-C stops"
exec python3 -m http.server --bind 127.0.0.1 "$port"

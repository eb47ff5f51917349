#!/usr/bin/env bash
# Installs everything the project needs, every version pinned. Idempotent: a tool already at the pinned
# version is left alone, so a second run takes seconds. See ../shared/TOOLCHAIN.md for why each step is
# done the way it is on these machines.
set -euo pipefail
cd "$(dirname "$0")/.."

# Pinned versions. WASM_BINDGEN must equal the `wasm-bindgen = "=X"` pin in Cargo.toml (checked below).
WASM_BINDGEN=0.2.130
WASM_PACK=0.15.1

log() { printf '\033[1msetup:\033[0m %s\n' "$*"; }

# 1. Debian packages: the browser and its driver for browser and e2e tests, ffmpeg for the fake webcam clip.
need_apt=()
for pkg in chromium chromium-driver ffmpeg; do
  dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "ok installed" || need_apt+=("$pkg")
done
if [ ${#need_apt[@]} -gt 0 ]; then
  log "apt-get install ${need_apt[*]}"
  SUDO=""; [ "$(id -u)" -eq 0 ] || SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${need_apt[@]}" >/dev/null
fi

# 2. Rust: the wasm target and the components the test command uses.
rustup target list --installed | grep -qx wasm32-unknown-unknown || rustup target add wasm32-unknown-unknown
rustup component list --installed | grep -q '^rustfmt' || rustup component add rustfmt
rustup component list --installed | grep -q '^clippy' || rustup component add clippy

grep -q "wasm-bindgen = \"=$WASM_BINDGEN\"" Cargo.toml || {
  echo "setup: Cargo.toml must pin wasm-bindgen = \"=$WASM_BINDGEN\" (the CLI below is built to match it)" >&2
  exit 1
}

# 3. wasm-bindgen CLI (and its test runner) at exactly the library's version. Its published lock file
# names a webpki-roots the registry lacks, so when the locked install fails we unpack the crate, update
# that one entry, and install from the unpacked source with the rest of the lock intact.
if [ "$(wasm-bindgen --version 2>/dev/null || true)" != "wasm-bindgen $WASM_BINDGEN" ]; then
  log "cargo install wasm-bindgen-cli $WASM_BINDGEN"
  if ! cargo install wasm-bindgen-cli --version "$WASM_BINDGEN" --locked --force 2>/tmp/wasm-bindgen-install.log; then
    crate=$(ls ~/.cargo/registry/cache/*/wasm-bindgen-cli-"$WASM_BINDGEN".crate 2>/dev/null | head -n 1 || true)
    if [ -z "$crate" ]; then
      # Fetch the .crate into the registry cache through an empty throwaway package.
      tmp=$(mktemp -d)
      (cd "$tmp" && cargo init -q --name fetch_cli && cargo add -q "wasm-bindgen-cli@=$WASM_BINDGEN" --no-default-features >/dev/null 2>&1 && cargo fetch -q) || true
      crate=$(ls ~/.cargo/registry/cache/*/wasm-bindgen-cli-"$WASM_BINDGEN".crate | head -n 1)
      rm -rf "$tmp"
    fi
    src=$(mktemp -d)
    tar -xzf "$crate" -C "$src"
    (cd "$src/wasm-bindgen-cli-$WASM_BINDGEN" && cargo update -q -p webpki-roots@1.0.11 && cargo install --path . --locked --force)
    rm -rf "$src"
  fi
fi

# 4. wasm-pack; with the matching wasm-bindgen on PATH it uses that one and downloads nothing.
if [ "$(wasm-pack --version 2>/dev/null || true)" != "wasm-pack $WASM_PACK" ]; then
  log "cargo install wasm-pack $WASM_PACK"
  cargo install wasm-pack --version "$WASM_PACK" --locked --force
fi

# 5. npm devDependencies from the lock file: binaryen (wasm-opt), playwright-core (drives Debian's
# Chromium; it downloads no browser) and @techstark/opencv-js (the browser benchmark's baseline).
if [ ! -d node_modules ] || [ package-lock.json -nt node_modules/.package-lock.json ]; then
  log "npm ci"
  npm ci --no-audit --no-fund --loglevel=error
fi

log "ready: $(wasm-bindgen --version), $(wasm-pack --version), $(chromium --version 2>/dev/null | head -n 1), $(node_modules/.bin/wasm-opt --version)"

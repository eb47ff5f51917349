# Sourced by make-clip.sh and make-sample.sh: walkers_frames DIR renders the walkers clip
# (examples/walkers_clip.rs: three of our rendered people walking, 640x480, 10 fps) into DIR as
# frame-0001.ppm ... and prints the ffmpeg input arguments for it, one per line; it fails (printing
# nothing) if the example cannot be built or run. The fallback for when vtest.webm is absent.
walkers_frames() {
  local dir=$1 repo
  repo=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
  mkdir -p "$dir"
  (cd "$repo" && cargo run -q --features train --example walkers_clip -- --out "$dir" --frames 40) >&2 || return 1
  printf '%s\n' -framerate 10 -i "$dir/frame-%04d.ppm"
}

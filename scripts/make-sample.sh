#!/usr/bin/env bash
# Makes the demo's bundled sample clip, www/sample/sample.webm (not committed: /www/sample/ is in
# .gitignore), which the page's "Sample clip" button plays.
#
#   bash scripts/make-sample.sh [--force]
#
# The clip is ../shared/data/video/vtest.webm (people walking; CLIP_SOURCE=/path/to/video to pick
# another), copied as it is, when present; otherwise our rendered walkers (examples/walkers_clip.rs,
# built with --features train) encoded to WebM, and if those cannot be rendered a few seconds of
# ffmpeg's synthetic testsrc2 pattern, so that the button still plays something (with nobody in
# it). An existing clip is kept unless --force.
set -euo pipefail
repo=$(cd "$(dirname "$0")/.." && pwd)
out="$repo/www/sample/sample.webm"
source=${CLIP_SOURCE:-$(dirname "$repo")/shared/data/video/vtest.webm}
if [ -f "$out" ] && [ "${1:-}" != "--force" ]; then
  exit 0
fi
mkdir -p "$(dirname "$out")"
tmp="$out.tmp.$$.webm"
frames="$out.frames.$$"
trap 'rm -rf "$tmp" "$frames"' EXIT
. "$repo/scripts/lib/walkers-frames.sh"
if [ -f "$source" ] && [[ "$source" == *.webm ]]; then
  cp "$source" "$tmp"
  from=$source
else
  command -v ffmpeg >/dev/null || { echo "make-sample: ffmpeg is missing (scripts/setup.sh installs it)" >&2; exit 1; }
  if [ -f "$source" ]; then
    input=(-i "$source")
    from=$source
  elif mapfile -t input < <(walkers_frames "$frames") && [ ${#input[@]} -gt 0 ]; then
    from="rendered walkers (examples/walkers_clip.rs)"
  else
    input=(-f lavfi -i "testsrc2=size=640x480:rate=15")
    from="ffmpeg testsrc2 (no people: vtest.webm is absent and the walkers could not be rendered)"
  fi
  ffmpeg -hide_banner -loglevel error -y "${input[@]}" -t 6 -an -c:v libvpx -deadline realtime -b:v 1M "$tmp"
fi
mv "$tmp" "$out"
echo "make-sample: $out ($(du -h "$out" | cut -f1), from $from)"

#!/usr/bin/env bash
# Makes the fake-webcam clip for the e2e tests: a few seconds of 640x480 MJPEG that Chromium plays in a
# loop as the camera (--use-file-for-fake-video-capture=OUT.mjpeg).
#
#   scripts/make-clip.sh OUT.mjpeg
#
# The source is ../shared/data/video/vtest.webm (people walking) when it is present, or
# CLIP_SOURCE=/path/to/video if set; otherwise our rendered walkers (examples/walkers_clip.rs, built
# with --features train), and if those cannot be rendered ffmpeg's synthetic `testsrc2` pattern, which
# moves but has nobody in it. Frames are not resampled in time, so consecutive frames always differ.
# OUT.source gets one word saying which it was: video, rendered or testsrc2.
set -euo pipefail

if [ $# -ne 1 ]; then
  echo "usage: $0 OUT.mjpeg" >&2
  exit 2
fi
out=$1
repo=$(cd "$(dirname "$0")/.." && pwd)
source=${CLIP_SOURCE:-$(dirname "$repo")/shared/data/video/vtest.webm}

# Length and size of the clip: long enough to show motion, short enough to stay small (about 1 MB).
SECONDS_OF_VIDEO=4
SIZE=640x480
# JPEG quality (2 = best .. 31 = worst).
QUALITY=5

command -v ffmpeg >/dev/null || { echo "make-clip: ffmpeg is missing (scripts/setup.sh installs it)" >&2; exit 1; }
mkdir -p "$(dirname "$out")"
tmp="$out.tmp.$$"
. "$repo/scripts/lib/walkers-frames.sh"
frames="$out.frames.$$"
trap 'rm -rf "$tmp" "$frames"' EXIT
if [ -f "$source" ]; then
  input=(-i "$source")
  from=$source kind=video
elif mapfile -t input < <(walkers_frames "$frames") && [ ${#input[@]} -gt 0 ]; then
  from="rendered walkers (examples/walkers_clip.rs)" kind=rendered
else
  input=(-f lavfi -i "testsrc2=size=$SIZE:rate=15")
  from="ffmpeg testsrc2" kind=testsrc2
fi
ffmpeg -hide_banner -loglevel error -y "${input[@]}" -t "$SECONDS_OF_VIDEO" \
  -vf "scale=$SIZE,format=yuvj420p" -an -c:v mjpeg -q:v "$QUALITY" -f mjpeg "$tmp"
mv "$tmp" "$out"
echo "$kind" > "$out.source"
echo "make-clip: $out ($(du -h "$out" | cut -f1), from $from)"

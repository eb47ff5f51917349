#!/usr/bin/env bash
# Native speed, single-threaded, on the same frames in the same run: our detector (`cascade-pose bench
# --model`, per stage) against OpenCV's HOG people detector (scripts/opencv-hog.py, scale 1.05,
# stride 8), with the ratio.
#
#   bash scripts/bench-native.sh MODEL [FRAMES_DIR] [ROUNDS] [-- detector options of `bench --model`]
#
# FRAMES_DIR holds the frames (PNG or JPEG, any size); by default 640x480 frames made with ffmpeg from
# ../shared/data/video/vtest-frames (every 10th of the first 150) in target/bench/frames640. Each
# detector goes over them ROUNDS times (default 20); their order alternates round by round so that
# the machine's load falls on both.
set -euo pipefail
cd "$(dirname "$0")/.."
MODEL="${1:?usage: scripts/bench-native.sh MODEL [FRAMES_DIR] [ROUNDS] [-- detector options]}"
shift
FRAMES="target/bench/frames640"
ROUNDS=20
if [ $# -gt 0 ] && [ "$1" != "--" ]; then FRAMES="$1"; shift; fi
if [ $# -gt 0 ] && [ "$1" != "--" ]; then ROUNDS="$1"; shift; fi
[ "${1:-}" = "--" ] && shift
EXTRA=("$@")

if [ ! -d "$FRAMES" ]; then
  src=../shared/data/video/vtest-frames
  [ -d "$src" ] || { echo "bench-native: no $FRAMES and no $src to make 640x480 frames from" >&2; exit 1; }
  mkdir -p "$FRAMES"
  for i in $(seq 1 10 150); do
    f=$(printf '%04d' "$i")
    ffmpeg -loglevel error -y -i "$src/$f.jpg" -vf scale=640:480 "$FRAMES/$f.png"
  done
fi
cargo build --release --features train --bin cascade-pose
bash scripts/setup-opencv.sh >/dev/null
PY="${CASCADE_POSE_OPENCV_VENV:-/tmp/cascade-pose-opencv}/bin/python"
mkdir -p target/bench
shopt -s nullglob
images=("$FRAMES"/*.png "$FRAMES"/*.jpg)
[ ${#images[@]} -gt 0 ] || { echo "bench-native: no frames in $FRAMES" >&2; exit 1; }
# One pose-set document listing the frames, for OpenCV's script.
"$PY" - "$PWD/target/bench/frames.json" "${images[@]}" <<'PY'
import json, sys, cv2
out, files = sys.argv[1], sys.argv[2:]
imgs = []
for f in files:
    h, w = cv2.imread(f, cv2.IMREAD_GRAYSCALE).shape
    imgs.append({"file": __import__("os").path.abspath(f), "width": w, "height": h, "people": []})
json.dump({"joint_names": [], "images": imgs}, open(out, "w"))
PY
: > target/bench/ours.txt
: > target/bench/hog-ms.txt
for r in $(seq 1 "$ROUNDS"); do
  run_ours() { target/release/cascade-pose bench --model "$MODEL" "${images[@]}" --frames 1 "${EXTRA[@]}" | tail -1 >> target/bench/ours.txt; }
  run_hog() {
    "$PY" scripts/opencv-hog.py --annotations target/bench/frames.json --out target/bench/hog.json >/dev/null
    "$PY" -c 'import json; [print(i["ms"]) for i in json.load(open("target/bench/hog.json"))["images"] if "ms" in i]' >> target/bench/hog-ms.txt
  }
  if [ $((r % 2)) -eq 0 ]; then run_ours; run_hog; else run_hog; run_ours; fi
done
"$PY" - "$ROUNDS" "${#images[@]}" <<'PY'
import statistics, sys
rounds, n = sys.argv[1], sys.argv[2]
# Each `bench --frames 1` line: size, then p50 / p90 of pyramid, histograms, cascades, peaks, total,
# then windows, passed, blocks per window, people; the p50 of one round is over its frames.
rows = [l.split() for l in open("target/bench/ours.txt") if l.strip()]
col = lambda k: statistics.median(float(r[1 + 3 * k]) for r in rows)
ours = {name: col(k) for k, name in enumerate(["pyramid", "histograms", "cascades", "peaks", "total"])}
hog = [float(l) for l in open("target/bench/hog-ms.txt") if l.strip()]
hog_p50 = statistics.median(hog)
print(f"{n} frames of {rows[0][0]}, {rounds} rounds each, single thread, same run")
print("ours (median of per-round medians): " + ", ".join(f"{k} {v:.2f} ms" for k, v in ours.items()))
print(f"OpenCV HOG (median over all frames): {hog_p50:.2f} ms")
print(f"OpenCV / ours: {hog_p50 / ours['total']:.2f}x")
PY

#!/usr/bin/env bash
# Scores a detector model on the held-out real images, next to OpenCV's HOG people detector on the
# same images in the same run (the detector issue's accuracy table):
#
#   bash scripts/eval-detector.sh MODEL [OUT_DIR] [-- extra detect options]
#
# - TUD-Pedestrians, the held-out sequences (66 side-view walkers);
# - LSP, the test split (1,000 sports photos cropped to the person), both detectors with a 48 px
#   replicated border (without one a person filling the photo has no room for the window's margins);
# - INRIA, the held-out person-free photos (false positives per image).
#
# Needs ../shared/data (the data sets) and PyPI (scripts/setup-opencv.sh installs OpenCV, pinned).
# Writes the annotation sets, both detectors' predictions and the reports to OUT_DIR
# (target/eval-detector by default). Both detectors run single-threaded.
set -euo pipefail
cd "$(dirname "$0")/.."

MODEL="${1:?usage: scripts/eval-detector.sh MODEL [OUT_DIR] [-- detect options]}"
shift
OUT="target/eval-detector"
if [ $# -gt 0 ] && [ "$1" != "--" ]; then OUT="$1"; shift; fi
[ "${1:-}" = "--" ] && shift
EXTRA=("$@")
DATA="../shared/data"
[ -d "$DATA" ] || { echo "eval-detector: $DATA is missing: the held-out images come from there" >&2; exit 1; }

cargo build --release --features train --bin cascade-pose
CP=target/release/cascade-pose
bash scripts/setup-opencv.sh
PY="${CASCADE_POSE_OPENCV_VENV:-/tmp/cascade-pose-opencv}/bin/python"

mkdir -p "$OUT"
"$CP" eval sets --out "$OUT/sets" --data "$DATA"
for set in tud lsp neg; do
  case "$set" in
    tud) ann="$OUT/sets/tud-test.json"; pad=0 ;;
    lsp) ann="$OUT/sets/lsp-test.json"; pad=48 ;;
    neg) ann="$OUT/sets/inria-neg-test.json"; pad=0 ;;
  esac
  "$CP" detect --from "$ann" --model "$MODEL" --json "$OUT/ours-$set.json" --border "$pad" "${EXTRA[@]}" 2>/dev/null
  "$PY" scripts/opencv-hog.py --annotations "$ann" --out "$OUT/hog-$set.json" --pad "$pad" >/dev/null
  for who in ours hog; do
    echo "== $set: $who =="
    "$CP" eval --annotations "$ann" --predictions "$OUT/$who-$set.json" | tee "$OUT/report-$who-$set.txt"
  done
done

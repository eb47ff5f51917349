#!/usr/bin/env bash
# Installs OpenCV's Python bindings, pinned, into their own virtual environment, for the HOG people
# detector baseline (scripts/opencv-hog.py). For comparison only: neither the library nor the default
# test command needs it. Idempotent: a venv already holding the pinned versions is left alone.
#
#   bash scripts/setup-opencv.sh            # venv at $CASCADE_POSE_OPENCV_VENV (default /tmp/cascade-pose-opencv)
#   "$CASCADE_POSE_OPENCV_VENV/bin/python" scripts/opencv-hog.py --help
set -euo pipefail

# 4.x: OpenCV 5 removed the HOG people detector. opencv-python-headless 4.14 requires numpy >= 2 on
# Python >= 3.9; numpy 2.4.6 is the release pip resolves for it on CPython 3.11 (checked: the wheel
# imports and builds the default people detector).
OPENCV=4.14.0.94
NUMPY=2.4.6
VENV="${CASCADE_POSE_OPENCV_VENV:-/tmp/cascade-pose-opencv}"
PYTHON="${CASCADE_POSE_OPENCV_PYTHON:-python3.11}"

log() { printf '\033[1msetup-opencv:\033[0m %s\n' "$*"; }

# What a working venv prints: cv2.__version__ has no wheel build number (4.14.0), hence ${OPENCV%.*}.
check='import cv2, numpy
h = cv2.HOGDescriptor()
h.setSVMDetector(cv2.HOGDescriptor_getDefaultPeopleDetector())
print(cv2.__version__, numpy.__version__)'

if [ -x "$VENV/bin/python" ] && [ "$("$VENV/bin/python" -c "$check" 2>/dev/null || true)" = "${OPENCV%.*} $NUMPY" ]; then
  log "OpenCV ${OPENCV%.*} and numpy $NUMPY already in $VENV"
  exit 0
fi

command -v "$PYTHON" >/dev/null || { echo "setup-opencv: $PYTHON not found (set CASCADE_POSE_OPENCV_PYTHON)" >&2; exit 1; }
"$PYTHON" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))' ||
  log "warning: $PYTHON is not CPython 3.11; the pins were checked on 3.11 only"

if [ ! -x "$VENV/bin/python" ]; then
  log "python -m venv $VENV"
  "$PYTHON" -m venv "$VENV"
fi
log "pip install opencv-python-headless==$OPENCV numpy==$NUMPY"
"$VENV/bin/python" -m pip install --quiet --disable-pip-version-check \
  "opencv-python-headless==$OPENCV" "numpy==$NUMPY"

got="$("$VENV/bin/python" -c "$check")"
[ "$got" = "${OPENCV%.*} $NUMPY" ] || { echo "setup-opencv: the venv has '$got', expected '${OPENCV%.*} $NUMPY'" >&2; exit 1; }
log "ready: $VENV/bin/python (OpenCV ${OPENCV%.*}, numpy $NUMPY)"

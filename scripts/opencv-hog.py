#!/usr/bin/env python3
"""OpenCV's HOG people detector (Dalal & Triggs, CVPR 2005: the default 64x128 INRIA-trained linear
SVM that OpenCV ships) on every image of a pose-set annotation file, written as pose-set predictions
that `cascade-pose eval --annotations A.json --predictions P.json` scores. A baseline for comparison
only; neither the library nor its tests need it. Set up its Python with scripts/setup-opencv.sh:

    bash scripts/setup-opencv.sh
    /tmp/cascade-pose-opencv/bin/python scripts/opencv-hog.py --annotations tud-test.json --out hog-tud.json

What it does, per image of A (in A's order):
- reads it with cv2.imread in colour (BGR, OpenCV's default); OpenCV's HOG then takes, at each
  pixel, the gradient of the channel with the largest magnitude, as Dalal & Triggs did;
- with --pad PX, adds PX pixels of replicated border on every side (cv2.BORDER_REPLICATE) before
  detection and shifts the boxes back, so that people filling small images (LSP) still fit a window
  with its margins; boxes may then reach outside the image; an image (padded) smaller than the
  64x128 window is not scanned (OpenCV 4.14's detectMultiScale crashes on one): no detections, no `ms`;
- runs HOGDescriptor.detectMultiScale(hitThreshold, winStride=(stride, stride), scale,
  groupThreshold) with OpenCV's own grouping of overlapping windows; `ms` is the time of that call
  alone (time.perf_counter), single-threaded unless --threads says otherwise (cv2.setNumThreads);
- writes each detection as a person with `box`, `score` (the SVM weight detectMultiScale returns) and
  no joints (`joint_names` is empty, so eval scores detection only).

Boxes. The default (--box body) is the body box of our detector (src/detect.rs, src/window.rs): from
the top of the head to the ground under the feet, half the body height wide, centred; so the two
detectors are scored with the same convention. In OpenCV's 64x128 window (INRIA's 96x160 crops
less their 16 px margins) the person is about 96 px tall, from y = 16 to y = 112, centred. Checked on
the TUD *training* sequences (179 of 232 people found, the window nearest each labelled body): the
labelled head top sits at y = 18.2 (quartiles 13.9-23.2), the ground at y = 115.9 (110.6-124.1), the
pelvis 3 px right of the window's centre (of 128). Scored on those images, the body mapped to the
nominal 16..112 gives AP@0.5 0.631 (detection rate 0.754, 0.26 FP/image), to the measured 18..116
0.616, the raw windows 0.247: the nominal INRIA framing is kept. TUD's own boxes are not body boxes:
they start about 9 % of the body height above the head and are 0.44 (10th-90th percentile 0.29-0.61)
body heights wide, so a perfect body box centred on a TUD box overlaps it at IoU 0.74 (quartiles
0.67-0.81), and 10 of the 298 below the 0.5 of a match. A TUD-shaped mapping (top 9.4 % of the body
above the head, 0.44 body heights wide) gives 0.663 on the same images, but it would favour OpenCV
over our detector, whose boxes are body boxes: the comparison is fair only in one convention.
--box window writes the raw 64x128 windows instead.
"""

import argparse
import json
import os
import sys
import time

# OpenCV's detection window, px, and where the body lies in it: the INRIA framing (module docs).
WINDOW_WIDTH = 64
WINDOW_HEIGHT = 128.0
BODY_TOP = 16.0
BODY_BOTTOM = 112.0


def body_box(x, y, w, h):
    """Our body box [x1, y1, x2, y2] of a detection window (x, y, w, h) in image pixels."""
    top = y + h * BODY_TOP / WINDOW_HEIGHT
    bottom = y + h * BODY_BOTTOM / WINDOW_HEIGHT
    centre = x + w / 2.0
    half_width = (bottom - top) / 4.0
    return [centre - half_width, top, centre + half_width, bottom]


def parse_args(argv):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--annotations", required=True, help="pose-set JSON whose images to scan")
    p.add_argument("--out", required=True, help="pose-set JSON predictions to write")
    p.add_argument("--scale", type=float, default=1.05, help="pyramid scale step (OpenCV's default 1.05)")
    p.add_argument("--stride", type=int, default=8, help="window stride in pixels (default 8)")
    p.add_argument("--pad", type=int, default=0, help="replicated border added on every side, px (default 0)")
    p.add_argument("--threads", type=int, default=1, help="cv2.setNumThreads (default 1)")
    p.add_argument("--hit-threshold", type=float, default=0.0, help="SVM score a window needs (default 0)")
    p.add_argument("--group-threshold", type=int, default=2, help="detectMultiScale's grouping threshold (default 2)")
    p.add_argument("--box", choices=["body", "window"], default="body", help="box convention (module docs)")
    a = p.parse_args(argv)
    if not a.scale > 1.0:
        p.error("--scale must be above 1")
    if a.stride < 1 or a.pad < 0 or a.threads < 1:
        p.error("--stride and --threads must be at least 1, --pad at least 0")
    return a


def main(argv):
    a = parse_args(argv)
    try:
        import cv2
    except ImportError:
        sys.exit("opencv-hog: cv2 not found: run scripts/setup-opencv.sh and use its venv's python")
    cv2.setNumThreads(a.threads)
    try:
        with open(a.annotations, encoding="utf-8") as f:
            doc = json.load(f)
        images = doc["images"]
    except (OSError, ValueError, KeyError, TypeError) as e:
        sys.exit(f"opencv-hog: {a.annotations}: not a pose-set document ({e})")
    folder = os.path.dirname(os.path.abspath(a.annotations))

    hog = cv2.HOGDescriptor()  # 64x128 window, 8x8 cells, 16x16 blocks, 9 bins: Dalal & Triggs
    hog.setSVMDetector(cv2.HOGDescriptor_getDefaultPeopleDetector())
    out_images = []
    total_ms = 0.0
    found = 0
    too_small = 0
    for image in images:
        name = image["file"]
        path = name if os.path.isabs(name) else os.path.join(folder, name)
        img = cv2.imread(path, cv2.IMREAD_COLOR)
        if img is None:
            sys.exit(f"opencv-hog: {path}: cannot be read as an image")
        height, width = img.shape[:2]
        if a.pad:
            img = cv2.copyMakeBorder(img, a.pad, a.pad, a.pad, a.pad, cv2.BORDER_REPLICATE)
        if img.shape[1] < WINDOW_WIDTH or img.shape[0] < WINDOW_HEIGHT:
            # No window fits, and OpenCV 4.14 crashes (SIGSEGV) on such images: nothing is found.
            too_small += 1
            out_images.append({"file": name, "width": width, "height": height, "people": []})
            continue
        t = time.perf_counter()
        rects, weights = hog.detectMultiScale(
            img,
            hitThreshold=a.hit_threshold,
            winStride=(a.stride, a.stride),
            scale=a.scale,
            groupThreshold=a.group_threshold,
        )
        ms = (time.perf_counter() - t) * 1000.0
        total_ms += ms
        people = []
        for (x, y, w, h), s in zip(rects, list(weights.ravel()) if len(rects) else []):
            x, y = float(x) - a.pad, float(y) - a.pad
            box = body_box(x, y, float(w), float(h)) if a.box == "body" else [x, y, x + float(w), y + float(h)]
            people.append({"box": [round(v, 2) for v in box], "score": round(float(s), 4), "joints": []})
        found += len(people)
        out_images.append({"file": name, "width": width, "height": height, "ms": round(ms, 2), "people": people})

    out = {
        "joint_names": [],
        "detector": f"OpenCV {cv2.__version__} HOGDescriptor default people detector",
        "options": {
            "scale": a.scale,
            "stride": a.stride,
            "pad": a.pad,
            "threads": a.threads,
            "hit_threshold": a.hit_threshold,
            "group_threshold": a.group_threshold,
            "box": a.box,
        },
        "images": out_images,
    }
    with open(a.out, "w", encoding="utf-8") as f:
        json.dump(out, f, indent=1)
    scanned = len(images) - too_small
    mean = total_ms / scanned if scanned else 0.0
    print(f"wrote {a.out}: {len(images)} images, {found} detections, {mean:.1f} ms per scanned image"
          " (detectMultiScale only)")
    if too_small:
        print(f"  {too_small} images smaller than the {WINDOW_WIDTH}x{WINDOW_HEIGHT:.0f} window were not scanned"
              " (no detections, no `ms`); --pad PX makes room")


if __name__ == "__main__":
    main(sys.argv[1:])

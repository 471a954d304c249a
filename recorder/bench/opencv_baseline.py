"""The OpenCV baseline of `wingers bench vision`: for each frame, HSV
conversion, cv2.inRange per colour and connectedComponentsWithStats per
mask, timed per frame. Reads raw RGB frames from a file; prints JSON."""

import json
import sys
import time

import cv2
import numpy as np

# Five colours as HSV boxes on OpenCV's 0-180 hue scale.
COLOURS = {
    "orange": ((5, 140, 100), (16, 255, 255)),
    "yellow": ((22, 140, 100), (34, 255, 255)),
    "green": ((50, 140, 100), (75, 255, 255)),
    "blue": ((100, 140, 80), (125, 255, 255)),
    "pink": ((150, 120, 100), (175, 255, 255)),
}


def main():
    path, width, height = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
    raw = np.fromfile(path, dtype=np.uint8)
    frames = raw.reshape(-1, height, width, 3)
    cv2.setNumThreads(1)
    times_ms = []
    blobs = 0
    for frame in frames:
        t0 = time.perf_counter()
        hsv = cv2.cvtColor(frame, cv2.COLOR_RGB2HSV)
        for lo, hi in COLOURS.values():
            mask = cv2.inRange(hsv, np.array(lo, np.uint8), np.array(hi, np.uint8))
            n, _, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=4)
            blobs += int((stats[1:, cv2.CC_STAT_AREA] >= 4).sum())
        times_ms.append((time.perf_counter() - t0) * 1e3)
    times_ms.sort()
    print(json.dumps({
        "frames": len(times_ms),
        "median_ms": times_ms[len(times_ms) // 2],
        "p99_ms": times_ms[min(len(times_ms) - 1, len(times_ms) * 99 // 100)],
        "blobs": blobs,
        "opencv": cv2.__version__,
    }))


if __name__ == "__main__":
    main()

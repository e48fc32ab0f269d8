#!/usr/bin/env python3
"""Python reference for the perception benchmark: the same models, pre-processing and per-frame
work as the Rust offline backend (detect people; per person: face detection, face mesh, colour
measurement of torso and hair), with onnxruntime + numpy + Pillow.

    python3 reference.py --models DIR --photos DIR [--iterations N] [--threads T] [--in-flight K]

Prints one JSON object: per-frame milliseconds (mean over iterations, per photo and overall),
the time inside onnxruntime's run, and the people and faces found (to check both sides did the
same work). `socrates bench-perception` runs this and the Rust side in one go.
"""
import argparse
import glob
import json
import math
import os
import threading
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import onnxruntime as ort
from PIL import Image

ORT_SECONDS = 0.0
# Intervals of ORT runs (start, end), for the pipelined pass's busy time (their union).
ORT_INTERVALS = None
ORT_LOCK = threading.Lock()


def run(sess, feeds, outputs):
    global ORT_SECONDS
    t = time.perf_counter()
    result = sess.run(outputs, feeds)
    end = time.perf_counter()
    with ORT_LOCK:
        ORT_SECONDS += end - t
        if ORT_INTERVALS is not None:
            ORT_INTERVALS.append((t, end))
    return result


def union_seconds(intervals):
    total, cur_start, cur_end = 0.0, None, None
    for s, e in sorted(intervals):
        if cur_end is None or s > cur_end:
            if cur_end is not None:
                total += cur_end - cur_start
            cur_start, cur_end = s, e
        else:
            cur_end = max(cur_end, e)
    if cur_end is not None:
        total += cur_end - cur_start
    return total


def sigmoid(x):
    return 1.0 / (1.0 + np.exp(-x))


def iou(a, b):
    ix = max(0.0, min(a[2], b[2]) - max(a[0], b[0]))
    iy = max(0.0, min(a[3], b[3]) - max(a[1], b[1]))
    inter = ix * iy
    union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter
    return 0.0 if union <= 0 else inter / union


def nms(items, thr):
    items = sorted(items, key=lambda d: -d[1])
    kept = []
    for box, score in items:
        if all(iou(k[0], box) < thr for k in kept):
            kept.append((box, score))
    return kept


class Models:
    def __init__(self, folder, threads):
        so = ort.SessionOptions()
        so.intra_op_num_threads = threads
        # The same session options as the Rust side: no spinning workers between runs.
        so.add_session_config_entry("session.intra_op.allow_spinning", "0")
        mk = lambda f: ort.InferenceSession(os.path.join(folder, f), so, providers=["CPUExecutionProvider"])
        self.yolox = mk("yolox_nano.onnx")
        self.face = mk("face_detection_short_range.onnx")
        self.mesh = mk("face_landmark.onnx")
        a = []
        for grid, per in ((16, 2), (8, 6)):
            for y in range(grid):
                for x in range(grid):
                    for _ in range(per):
                        a.append(((x + 0.5) / grid, (y + 0.5) / grid))
        self.anchors = np.array(a, dtype=np.float32)

    def people(self, img):
        h, w = img.shape[:2]
        r = min(416 / h, 416 / w)
        nw, nh = max(1, round(w * r)), max(1, round(h * r))
        resized = np.asarray(Image.fromarray(img).resize((nw, nh), Image.BILINEAR), dtype=np.float32)
        canvas = np.full((416, 416, 3), 114.0, dtype=np.float32)
        canvas[:nh, :nw] = resized[:, :, ::-1]  # BGR
        # Contiguous, as ONNX Runtime wants it: a transposed view would be copied inside the run
        # and counted as ONNX Runtime's time.
        x = np.ascontiguousarray(canvas.transpose(2, 0, 1)[None])
        out = run(self.yolox, {"images": x}, ["output"])[0][0]
        dets, row = [], 0
        for s in (8, 16, 32):
            g = 416 // s
            o = out[row:row + g * g]
            row += g * g
            gy, gx = np.divmod(np.arange(g * g), g)
            score = o[:, 4] * o[:, 5]
            for i in np.nonzero(score >= 0.3)[0]:
                cx = (o[i, 0] + gx[i]) * s / r
                cy = (o[i, 1] + gy[i]) * s / r
                bw = math.exp(o[i, 2]) * s / r
                bh = math.exp(o[i, 3]) * s / r
                dets.append(((max(0, cx - bw / 2), max(0, cy - bh / 2), min(w, cx + bw / 2), min(h, cy + bh / 2)), float(score[i])))
        return nms(dets, 0.45)

    @staticmethod
    def square_crop(img, x0, y0, side, out):
        h, w = img.shape[:2]
        step = side / out
        offs = np.array([0.25, 0.75])
        xs = x0 + (np.arange(out)[:, None] + offs[None, :]) * step  # out x 2
        ys = y0 + (np.arange(out)[:, None] + offs[None, :]) * step
        acc = np.zeros((out, out, 3), dtype=np.float32)
        for dy in range(2):
            for dx in range(2):
                sx = xs[:, dx].astype(int)
                sy = ys[:, dy].astype(int)
                valid = ((sx >= 0) & (sx < w))[None, :] & ((sy >= 0) & (sy < h))[:, None]
                px = img[np.clip(sy, 0, h - 1)][:, np.clip(sx, 0, w - 1)]
                acc += np.where(valid[..., None], px, 0)
        return acc / 4.0

    def faces(self, img, region):
        x0, y0, x1, y1 = region
        side = max(x1 - x0, y1 - y0, 2)
        crop = self.square_crop(img, x0, y0, side, 128)
        x = np.ascontiguousarray((crop / 127.5 - 1.0).transpose(2, 0, 1)[None], dtype=np.float32)
        reg, cls = run(self.face, {"input": x}, ["regressors", "classificators"])
        score = sigmoid(np.clip(cls[0, :, 0], -80, 80))
        faces = []
        for i in np.nonzero(score >= 0.5)[0]:
            ax, ay = self.anchors[i]
            r = reg[0, i]
            cx, cy = r[0] / 128 + ax, r[1] / 128 + ay
            fw, fh = r[2] / 128, r[3] / 128
            faces.append(((x0 + (cx - fw / 2) * side, y0 + (cy - fh / 2) * side, x0 + (cx + fw / 2) * side, y0 + (cy + fh / 2) * side), float(score[i])))
        return nms(faces, 0.3)

    def face_mesh(self, img, face):
        cx, cy = (face[0] + face[2]) / 2, (face[1] + face[3]) / 2
        side = max(face[2] - face[0], face[3] - face[1]) * 1.5
        x0, y0 = cx - side / 2, cy - side / 2
        crop = self.square_crop(img, x0, y0, side, 192)
        x = np.ascontiguousarray((crop / 255.0).transpose(2, 0, 1)[None], dtype=np.float32)
        pts, presence = run(self.mesh, {"input_1": x}, ["conv2d_20", "conv2d_30"])
        p = pts.reshape(-1, 3) * (side / 192)
        p[:, 0] += x0
        p[:, 1] += y0
        yaw = math.degrees(math.atan2(p[454, 2] - p[234, 2], p[454, 0] - p[234, 0]))
        return p, yaw


def lab(rgb):
    c = rgb.astype(np.float32) / 255.0
    lin = np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)
    m = np.array([[0.4124, 0.3576, 0.1805], [0.2126, 0.7152, 0.0722], [0.0193, 0.1192, 0.9505]], dtype=np.float32)
    xyz = lin @ m.T / np.array([0.95047, 1.0, 1.08883], dtype=np.float32)
    f = np.where(xyz > 0.008856, np.cbrt(xyz), 7.787 * xyz + 16 / 116)
    return np.stack([116 * f[:, 1] - 16, 500 * (f[:, 0] - f[:, 1]), 200 * (f[:, 1] - f[:, 2])], axis=1)


def sample(img, x1, y1, x2, y2):
    h, w = img.shape[:2]
    xa, ya, xb, yb = int(max(0, x1)), int(max(0, y1)), int(min(w, max(0, x2))), int(min(h, max(0, y2)))
    if xb <= xa or yb <= ya:
        return np.zeros((0, 3), dtype=np.uint8)
    # At most about 1000 pixels, as appearance::REGION_SAMPLES on the Rust side.
    step = max(1, int(math.sqrt((xb - xa) * (yb - ya) / 1000)))
    return img[ya:yb:step, xa:xb:step].reshape(-1, 3)


def measure(img, models, person):
    b = person[0]
    bw = b[2] - b[0]
    head = (b[0], b[1], b[2], min(b[3], b[1] + max(bw, (b[3] - b[1]) * 0.3)))
    faces = [f for f in models.faces(img, head) if f[0][2] - f[0][0] >= bw * 0.08]
    if not faces:
        return {"face": False}
    f = faces[0][0]
    pts, yaw = models.face_mesh(img, f)
    fw = f[2] - f[0]
    forehead, chin = pts[10, 1], pts[152, 1]
    fh = max(chin - forehead, f[3] - f[1])
    cx = (f[0] + f[2]) / 2
    torso = lab(sample(img, cx - 0.9 * fw, chin + 0.5 * fh, cx + 0.9 * fw, chin + 2.6 * fh))
    hair = lab(sample(img, cx - 0.4 * fw, forehead - 0.35 * fh, cx + 0.4 * fw, forehead - 0.02 * fh))
    med = lambda a: np.median(a, axis=0).tolist() if len(a) else None
    return {"face": True, "yaw": yaw, "torso": med(torso), "hair": med(hair)}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--models", required=True)
    ap.add_argument("--photos", required=True)
    ap.add_argument("--iterations", type=int, default=3)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--in-flight", type=int, default=2)
    a = ap.parse_args()
    models = Models(a.models, a.threads)
    photos = sorted(glob.glob(os.path.join(a.photos, "*.jpg")) + glob.glob(os.path.join(a.photos, "*.png")))
    per_photo, people, faces = {}, 0, 0
    global ORT_SECONDS
    ORT_SECONDS = 0.0
    total = 0.0
    for it in range(a.iterations + 1):  # the first pass warms up and is not timed
        if it == 1:
            ORT_SECONDS = 0.0
        for p in photos:
            t = time.perf_counter()
            img = np.asarray(Image.open(p).convert("RGB"))
            found = models.people(img)
            ms = [measure(img, models, person) for person in found]
            dt = time.perf_counter() - t
            if it > 0:
                total += dt
                per_photo.setdefault(os.path.basename(p), []).append(dt * 1000)
                if it == 1:
                    people += len(found)
                    faces += sum(m["face"] for m in ms)
    frames = len(photos) * a.iterations
    # The pipelined pass's runs add to ORT_SECONDS too: keep the one-at-a-time figure now.
    sequential_ort = ORT_SECONDS

    # Pipelined, as the Rust side's batch path: --in-flight frames at once (ONNX Runtime releases
    # the GIL while it runs).
    def frame(p):
        img = np.asarray(Image.open(p).convert("RGB"))
        return [measure(img, models, person) for person in models.people(img)]

    global ORT_INTERVALS
    ORT_INTERVALS = []
    t = time.perf_counter()
    with ThreadPoolExecutor(max_workers=a.in_flight) as pool:
        list(pool.map(frame, photos * a.iterations))
    piped = time.perf_counter() - t
    piped_ort = union_seconds(ORT_INTERVALS)
    ORT_INTERVALS = None
    print(json.dumps({
        "implementation": "python",
        "frames": frames,
        "ms_per_frame": total * 1000 / frames,
        "ort_ms_per_frame": sequential_ort * 1000 / frames,
        "pipelined_ms_per_frame": piped * 1000 / frames,
        "pipelined_ort_ms_per_frame": piped_ort * 1000 / frames,
        "per_photo_ms": {k: sum(v) / len(v) for k, v in per_photo.items()},
        "people": people,
        "faces": faces,
    }))


if __name__ == "__main__":
    main()

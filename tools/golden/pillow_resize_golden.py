"""Golden file for the Pillow-exact antialiased bilinear resize (tasks/vision/src/resample.rs).

Resizes formula images (no decoder involved) with Pillow's Image.resize(..., Image.BILINEAR), the
resize DETECTOR-EVALUATION.md's letterbox used, and records the sha256 of each output's RGB bytes.
Run: pip install Pillow==12.0.0 && python3 tools/golden/pillow_resize_golden.py > tasks/vision/tests/golden/pillow_resize.json
"""
import hashlib
import json

import numpy as np
import PIL
from PIL import Image


def formula(w, h):
    x, y = np.meshgrid(np.arange(w, dtype=np.int64), np.arange(h, dtype=np.int64))
    r = (x ^ y) & 255
    g = (3 * x + 7 * y) & 255
    b = ((x * x + y * y) >> 8) & 255
    return np.stack([r, g, b], axis=-1).astype(np.uint8)


cases = []
for (w, h, ow, oh) in [(1920, 960, 416, 208), (960, 960, 416, 416), (64, 40, 23, 11), (50, 30, 120, 70), (37, 53, 37, 20)]:
    src = Image.fromarray(formula(w, h), "RGB")
    out = np.asarray(src.resize((ow, oh), Image.BILINEAR))
    cases.append({
        "in": [w, h], "out": [ow, oh],
        "sha256": hashlib.sha256(out.tobytes()).hexdigest(),
        "first_12": out.reshape(-1)[:12].tolist(),
    })
print(json.dumps({"pillow": PIL.__version__, "filter": "BILINEAR", "image": "R=(x^y)&255, G=(3x+7y)&255, B=((x*x+y*y)>>8)&255", "cases": cases}, indent=1))

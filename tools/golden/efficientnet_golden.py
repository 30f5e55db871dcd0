#!/usr/bin/env python3
"""The reference forward of EfficientNet-Lite0 in numpy (NCHW, written from the network's definition, not from
the Rust port), and the golden files the Rust port is checked against (tasks/vision/tests/data/efficientnet/):

- `<name>.png`: 224x224 RGB crops of photos scikit-image ships with known content (resized to 256 on the short
  side with Pillow's bilinear filter, then the centre 224), the first of them the golden crop;
- `golden.json`: for each crop the reference's pooled 1280-d vector and 1000 ImageNet logits, on the weights
  as shipped (weights/efficientnet-lite0.safetensors) and on the f32 conversion when --f32 is given (the
  difference the f16 file makes).

    python3 -m venv /tmp/venv && /tmp/venv/bin/pip install numpy pillow scikit-image safetensors
    /tmp/venv/bin/python tools/golden/efficientnet_golden.py --weights weights/efficientnet-lite0.safetensors \
        [--f32 /tmp/lite0-f32.safetensors] --out tasks/vision/tests/data/efficientnet

The network: stem 3x3/2 conv 32 + BN + ReLU6; 16 inverted-residual blocks (1x1 expansion unless the ratio
is 1, kxk depthwise, 1x1 projection, each with BN; ReLU6 after the first two; no squeeze-excite; residual
where the stride is 1 and the channels match); head 1x1 conv 1280 + BN + ReLU6; global mean; the 1000-way
linear layer. Padding k // 2 on both sides, BN eps 1e-3. Input: RGB / 255 standardised by ImageNet's
mean (0.485, 0.456, 0.406) and std (0.229, 0.224, 0.225)."""
import argparse, json
from pathlib import Path

import numpy as np
from PIL import Image
from safetensors.numpy import load_file
from skimage import data

# (repeats, kernel, stride, expansion, in, out) per stage.
STAGES = [(1, 3, 1, 1, 32, 16), (2, 3, 2, 6, 16, 24), (2, 5, 2, 6, 24, 40), (3, 3, 2, 6, 40, 80),
          (3, 5, 1, 6, 80, 112), (4, 5, 2, 6, 112, 192), (1, 3, 1, 6, 192, 320)]
MEAN = np.array([0.485, 0.456, 0.406], np.float64)
STD = np.array([0.229, 0.224, 0.225], np.float64)
# scikit-image's photos and the ImageNet classes each must rank in its top 5.
PHOTOS = {
    "coffee": (data.coffee, {967: "espresso", 968: "cup", 504: "coffee mug"}),
    "chelsea": (data.chelsea, {281: "tabby cat", 282: "tiger cat", 285: "Egyptian cat"}),
    "rocket": (data.rocket, {657: "missile", 744: "projectile", 812: "space shuttle"}),
}


def conv(x, w, stride, groups=1):
    """x [C, H, W], w [O, C / groups, k, k], zero padding k // 2."""
    o, cg, k, _ = w.shape
    p = k // 2
    xp = np.pad(x, ((0, 0), (p, p), (p, p)))
    h = (x.shape[1] + 2 * p - k) // stride + 1
    wd = (x.shape[2] + 2 * p - k) // stride + 1
    if groups == x.shape[0] and cg == 1:
        out = np.zeros((o, h, wd))
        for dy in range(k):
            for dx in range(k):
                out += xp[:, dy : dy + stride * h : stride, dx : dx + stride * wd : stride] * w[:, 0, dy, dx][:, None, None]
        return out
    assert groups == 1
    cols = np.stack([xp[:, dy : dy + stride * h : stride, dx : dx + stride * wd : stride]
                     for dy in range(k) for dx in range(k)], axis=1)  # [C, k*k, h, w]
    return np.einsum("ctyx,oct->oyx", cols.reshape(x.shape[0], k * k, h, wd), w.reshape(o, cg, k * k))


def bn(x, t, name):
    scale = t[name + ".weight"] / np.sqrt(t[name + ".running_var"] + 1e-3)
    return (x - t[name + ".running_mean"][:, None, None]) * scale[:, None, None] + t[name + ".bias"][:, None, None]


def relu6(x):
    return np.clip(x, 0.0, 6.0)


def forward(t, img):
    """img: uint8 [224, 224, 3]. Returns (pooled 1280, logits 1000)."""
    x = ((img.astype(np.float64) / 255.0 - MEAN) / STD).transpose(2, 0, 1)
    x = relu6(bn(conv(x, t["_conv_stem.weight"], 2), t, "_bn0"))
    b = 0
    for repeats, k, stride, expand, cin, cout in STAGES:
        for r in range(repeats):
            s, i = (stride if r == 0 else 1), (cin if r == 0 else cout)
            n = f"_blocks.{b}."
            y = x
            if expand != 1:
                y = relu6(bn(conv(y, t[n + "_expand_conv.weight"], 1), t, n + "_bn0"))
            y = relu6(bn(conv(y, t[n + "_depthwise_conv.weight"], s, groups=y.shape[0]), t, n + "_bn1"))
            y = bn(conv(y, t[n + "_project_conv.weight"], 1), t, n + "_bn2")
            x = x + y if s == 1 and i == cout else y
            b += 1
    x = relu6(bn(conv(x, t["_conv_head.weight"], 1), t, "_bn1"))
    pooled = x.mean(axis=(1, 2))
    return pooled, t["_fc.weight"] @ pooled + t["_fc.bias"]


def centre_crop(rgb):
    im = Image.fromarray(rgb)
    w, h = im.size
    s = 256 / min(w, h)
    im = im.resize((max(224, round(w * s)), max(224, round(h * s))), Image.BILINEAR)
    w, h = im.size
    left, top = (w - 224) // 2, (h - 224) // 2
    return np.asarray(im.crop((left, top, left + 224, top + 224)).convert("RGB"))


def load(path):
    return {k: v.astype(np.float64) for k, v in load_file(path).items()}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--weights", required=True)
    ap.add_argument("--f32", help="the f32 conversion, to measure what the f16 file changes")
    ap.add_argument("--out", required=True)
    a = ap.parse_args()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    t = load(a.weights)
    t32 = load(a.f32) if a.f32 else None
    golden = {"weights": Path(a.weights).name, "photos": []}
    for name, (photo, labels) in PHOTOS.items():
        crop = centre_crop(photo())
        Image.fromarray(crop).save(out / f"{name}.png")
        pooled, logits = forward(t, crop)
        top5 = [int(i) for i in np.argsort(-logits)[:5]]
        hit = [labels[i] for i in top5 if i in labels]
        print(f"{name}: top-5 {top5}, expected classes among them: {hit or 'NONE'}")
        entry = {"name": name, "png": f"{name}.png", "expected_top5_any": sorted(labels),
                 "top5": top5, "pooled": [round(float(v), 7) for v in pooled],
                 "logits": [round(float(v), 6) for v in logits]}
        if t32 is not None:
            p32, l32 = forward(t32, crop)
            entry["f32_top5"] = [int(i) for i in np.argsort(-l32)[:5]]
            entry["f16_vs_f32_pooled_max_abs"] = float(np.abs(p32 - pooled).max())
            entry["f16_vs_f32_logits_max_abs"] = float(np.abs(l32 - logits).max())
            print(f"  f32 top-5 {entry['f32_top5']}; f16 - f32: pooled max |d| {entry['f16_vs_f32_pooled_max_abs']:.2e} "
                  f"(pooled max {np.abs(p32).max():.2f}), logits max |d| {entry['f16_vs_f32_logits_max_abs']:.2e}")
        golden["photos"].append(entry)
    (out / "golden.json").write_text(json.dumps(golden, indent=1) + "\n")


if __name__ == "__main__":
    main()

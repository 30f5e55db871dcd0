"""Decodes the real-scene JPEGs with Pillow (libjpeg-turbo) into PNGs, beside copies of their labels, so
`invigorate detect eval --data OUT` runs on exactly the pixels DETECTOR-EVALUATION.md used.
Run: pip install Pillow && python3 tools/golden/pillow_decode_scenes.py ../shared/data/real-scenes /tmp/scenes-pillow
"""
import os
import shutil
import sys

from PIL import Image

src, out = sys.argv[1], sys.argv[2]
for split in sorted(os.listdir(src)):
    images = os.path.join(src, split, "images")
    if not os.path.isdir(images):
        continue
    os.makedirs(os.path.join(out, split, "images"), exist_ok=True)
    shutil.copytree(os.path.join(src, split, "labels"), os.path.join(out, split, "labels"), dirs_exist_ok=True)
    for f in sorted(os.listdir(images)):
        stem = os.path.splitext(f)[0]
        Image.open(os.path.join(images, f)).convert("RGB").save(os.path.join(out, split, "images", stem + ".png"))

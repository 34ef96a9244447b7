"""Segment sizes of scikit-image's SLIC as SLidR / LiMoE ran it (slic(image, n_segments=150,
compactness=6, sigma=3, start_label=0) on the full 1600x900 image) on the six nuScenes camera
images of the fixtures (docs/fixtures.md), for tests/limoe/geometry/test_superpixels.cc.
Needs Debian's python3-skimage (0.19.3; `apt-get install --no-install-recommends python3-skimage`).
Regenerate with
    /usr/bin/python3 tests/limoe/geometry/reference/skimage_slic_sizes.py \
        /work/shared/fixtures > tests/limoe/geometry/reference/skimage_slic150_nuscenes_demo.txt
Output: one line per camera: name, segment count, then the segment sizes in pixels, ascending.
"""
import glob
import os
import sys

import numpy as np
import skimage
from PIL import Image
from skimage.segmentation import slic

root = sys.argv[1]
print("# skimage %s slic(n_segments=150, compactness=6, sigma=3, start_label=0), full resolution" % skimage.__version__)
for path in sorted(glob.glob(os.path.join(root, "mmdet3d/demo/data/nuscenes/*.jpg"))):
    camera = os.path.basename(path).split("__")[1]
    labels = slic(np.array(Image.open(path)), n_segments=150, compactness=6, sigma=3.0, start_label=0)
    sizes = np.sort(np.bincount(labels.ravel()))
    print(camera, len(sizes), " ".join(str(s) for s in sizes))

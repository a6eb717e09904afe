"""COLMAP images.txt (cam_from_world, qw qx qy qz tx ty tz) -> TUM trajectory
(world_from_cam), timestamps from a TUM-style image list ("t path")."""
import sys

import numpy as np

images_txt, image_list, out = sys.argv[1:4]
stamp = {}
for line in open(image_list):
    if line.startswith("#") or not line.strip():
        continue
    t, path = line.split()[:2]
    stamp[path.split("/")[-1]] = float(t)


def rot(qw, qx, qy, qz):
    return np.array([
        [1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qz * qw), 2 * (qx * qz + qy * qw)],
        [2 * (qx * qy + qz * qw), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qx * qw)],
        [2 * (qx * qz - qy * qw), 2 * (qy * qz + qx * qw), 1 - 2 * (qx * qx + qy * qy)]])


rows = []
lines = [l for l in open(images_txt) if not l.startswith("#")]
for header in lines[0::2]:
    f = header.split()
    qw, qx, qy, qz, tx, ty, tz = map(float, f[1:8])
    name = f[9]
    R = rot(qw, qx, qy, qz)
    c = -R.T @ np.array([tx, ty, tz])
    # world_from_cam rotation = R^T: conjugate quaternion.
    rows.append((stamp[name.split("/")[-1]], c, (-qx, -qy, -qz, qw)))
rows.sort()
with open(out, "w") as fo:
    fo.write("# COLMAP model as TUM: timestamp tx ty tz qx qy qz qw (world_from_cam)\n")
    for t, c, q in rows:
        fo.write("%.9f %.9f %.9f %.9f %.9f %.9f %.9f %.9f\n" % (t, c[0], c[1], c[2], *q))

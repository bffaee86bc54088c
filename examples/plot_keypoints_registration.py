"""
Keypoints on two scans, and their registration
==============================================

Two "scans" of the bunny: each keeps a different random 60 % of the vertices with a
little noise, and the second is moved to an unknown pose. :func:`cchsal.keypoints` finds
the salient maxima of each cloud; :func:`cchsal.register` with ``init="keypoints"``
matches FPFH descriptors at those keypoints (RANSAC, :func:`cchsal.coarse_register`) and
refines the pose with ICP. Open3D does the descriptors and RANSAC
(``pip install 'cchsal[keypoints]'``).
"""

import matplotlib.pyplot as plt
import numpy as np

import cchsal

rng = np.random.default_rng(0)
bunny = cchsal.read(cchsal.data.path("bunny")).points
diagonal = np.linalg.norm(np.ptp(bunny, axis=0))


def scan(points):
    """A random 60 % of the points, with noise of 0.1 % of the diagonal."""
    keep = rng.random(len(points)) < 0.6
    return points[keep] + rng.normal(scale=1e-3 * diagonal, size=(keep.sum(), 3))


a = scan(bunny)
pose = cchsal.rotation_about_axis(axis=(0.3, 1.0, 0.2), angle_deg=75, center=bunny.mean(axis=0))
pose[:3, 3] += (0.1, 0.0, 0.05)
b = scan(bunny) @ pose[:3, :3].T + pose[:3, 3]  # B = pose(A's bunny): the answer is pose's inverse

keys_a = cchsal.keypoints(a, count=300)
keys_b = cchsal.keypoints(b, count=300)
result = cchsal.register(b, a, init="keypoints")  # b onto a, from any pose
moved = b @ result.transform[:3, :3].T + result.transform[:3, 3]
error = result.transform @ pose  # the identity when the registration is exact
angle = np.degrees(np.arccos(np.clip((np.trace(error[:3, :3]) - 1) / 2, -1, 1)))
print(f"{len(a)} and {len(b)} points, 300 keypoints each")
print(f"rotation error {angle:.3f} degrees, translation error {np.linalg.norm(error[:3, 3]) / diagonal:.1e} of the diagonal")

fig, axes = plt.subplots(1, 3, figsize=(11, 3.8))
for ax, cloud, keys, title in [(axes[0], a, keys_a, "scan A"), (axes[1], b, keys_b, "scan B, moved")]:
    ax.scatter(cloud[:, 0], cloud[:, 1], s=0.2, c="0.7", rasterized=True)
    ax.scatter(cloud[keys, 0], cloud[keys, 1], s=6, c="crimson")
    ax.set_title(f"{title}: 300 keypoints")
axes[2].scatter(a[:, 0], a[:, 1], s=0.2, c="tab:blue", rasterized=True, label="A")
axes[2].scatter(moved[:, 0], moved[:, 1], s=0.2, c="tab:orange", rasterized=True, label="B registered")
axes[2].set_title("B registered onto A")
axes[2].legend(markerscale=20, loc="lower right")
for ax in axes:
    ax.set_aspect("equal")
    ax.set_axis_off()
fig.tight_layout()
plt.show()

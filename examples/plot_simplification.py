"""
Simplification that keeps salient detail
========================================

QEM edge collapse of the cow down to 1,000 triangles, once plain and once with saliency
weights, as ``cchsal simplify`` runs it: :func:`cchsal.saliency_weights` with
``mode="rank"`` (1 for the least salient 90 % of the vertices, rising to 10 at the most
salient), weights that order the collapses (``placement="plain"``), and no collapse that
turns a face by more than 30 degrees. The overall error stays that of plain QEM; the error
near the most salient vertices (eyes, horns, hooves, the udder) drops.
"""

import matplotlib.pyplot as plt
import numpy as np
import igl  # libigl, the metro extra

import cchsal

cow = cchsal.read(cchsal.data.path("cow"))
s = cchsal.saliency(cow)
target = 1000
reduction = 1 - target / len(cow.faces)  # the share of faces removed scales the weights' cap
options = {"target_faces": target, "placement": "plain", "max_normal_turn": 30}
runs = {
    "plain QEM": cchsal.simplify(cow.points, cow.faces, **options),
    "saliency-weighted QEM": cchsal.simplify(
        cow.points, cow.faces, weights=cchsal.saliency_weights(s, mode="rank", reduction=reduction), **options
    ),
}

salient = cow.points[s >= np.percentile(s, 90)]  # the original's 10 % most salient vertices
fig, axes = plt.subplots(1, 3, figsize=(10, 3.6))
axes[0].imshow(cchsal.render(cow.points, cow.faces, s, size=(380, 380), show_bar=False))
axes[0].set_title(f"saliency, {len(cow.faces)} faces")
for ax, (name, (points, faces)) in zip(axes[1:], runs.items()):
    error = cchsal.metro(cow.points, cow.faces, points, faces, rng=0)
    squared, _, _ = igl.point_mesh_squared_distance(salient, points, faces.astype(np.int64))
    near = np.sqrt(squared)
    print(f"{name}: {len(faces)} faces; Metro mean {error.mean_ab / error.diagonal:.2e} of the diagonal, "
          f"salient vertices {near.mean() / error.diagonal:.2e}")  # fmt: skip
    ax.imshow(cchsal.render(points, faces, None, size=(380, 380), show_bar=False, edges=True))
    ax.set_title(name)
for ax in axes:
    ax.set_axis_off()
fig.tight_layout()
plt.show()

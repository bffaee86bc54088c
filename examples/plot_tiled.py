"""
A tiled run, out of core
========================

:func:`cchsal.tiled_cch` cuts a cloud into tiles with a halo of one radius, computes the
histogram and the saliency tile by tile (in threads here, or on a Dask cluster with
``scheduler=``) and assembles them: the result is the in-memory result, to the last bit of
the histogram. The same engine reads LAS/LAZ and ``.npy`` files in chunks
(:func:`cchsal.saliency_file`, ``cchsal saliency BIG.laz --tiles auto``).
"""

import matplotlib.pyplot as plt
import numpy as np

import cchsal

horse = cchsal.read(cchsal.data.path("horse"))
points = horse.points  # a cloud: the tiled engine works on points alone

tiled = cchsal.tiled_cch(points, tiles=8, n_workers=2)
whole = cchsal.saliency(points)
print(f"{tiled.n_tiles} tiles, radius {tiled.radius:.4g}, {tiled.bins} bins")
print(f"largest difference to the in-memory saliency: {np.max(np.abs(tiled.saliency - whole)):.3g}")
print("seconds per phase:", {phase: round(t, 3) for phase, t in tiled.timings.items()})

fig, (left, right) = plt.subplots(1, 2, figsize=(9, 3.8), gridspec_kw={"width_ratios": [3, 2]})
left.imshow(cchsal.render(points, None, tiled.saliency, size=(420, 420), show_bar=False))
left.set_title("tiled saliency of the horse's vertices")
left.set_axis_off()
core, halo = tiled.tile_points.T
tiles = np.arange(len(core))
right.bar(tiles, core, label="core")
right.bar(tiles, halo, bottom=core, label="halo")
right.set_xlabel("tile")
right.set_ylabel("points")
right.set_title("points per tile")
right.legend()
fig.tight_layout()
plt.show()

"""
Saliency of the three shipped models
====================================

The default method (``"cch"``, the regional curvature co-occurrence histogram) on the cow,
the Stanford bunny and the horse that come with cchsal. Each model is read with
:func:`cchsal.read`, which keeps the file's vertex list, so the saliency lines up with the
vertices of the file.
"""

import matplotlib.pyplot as plt

import cchsal

fig, axes = plt.subplots(1, 3, figsize=(9, 3.4))
for ax, name in zip(axes, ["cow", "bunny", "horse"]):
    surface = cchsal.read(cchsal.data.path(name))
    s = cchsal.saliency(surface)  # (n,) float64, one value per vertex
    print(f"{name}: {surface.n_points} vertices, saliency {s.min():.3g} .. {s.max():.3g}")
    image = cchsal.render(surface.points, surface.faces, s, size=(360, 360), show_bar=False)
    ax.imshow(image)
    ax.set_title(f"{name} ({surface.n_points:,} vertices)")
    ax.set_axis_off()
fig.tight_layout()
plt.show()

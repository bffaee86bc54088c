"""
Saliency methods side by side
=============================

Every method of :data:`cchsal.METHODS` has the same signature, so comparing them is a
loop. Here the cow under five of them: the default regional CCH (``"cch"``), the paper's
CCH exactly (``"cch-paper"``), Lee et al.'s mesh saliency (``"lee"``), the magnitude of the
mean curvature (``"absh"``) and Pauly et al.'s surface variation. Each field is drawn with
its own color range.
"""

import matplotlib.pyplot as plt

import cchsal

cow = cchsal.read(cchsal.data.path("cow"))
methods = ["cch", "cch-paper", "lee", "absh", "surface-variation"]

fig, axes = plt.subplots(1, len(methods), figsize=(12, 3))
for ax, method in zip(axes, methods):
    result = cchsal.saliency_details(cow, method=method)
    print(f"{method:18s} {result.timings.get('saliency', float('nan')):.3f} s  {cchsal.METHODS[method].summary}")
    ax.imshow(cchsal.render(cow.points, cow.faces, result.saliency, size=(320, 320), show_bar=False))
    ax.set_title(method)
    ax.set_axis_off()
fig.tight_layout()
plt.show()

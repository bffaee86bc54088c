"""Headless pictures of per-point values on meshes and point clouds.

:func:`render` returns an ``(h, w, 3)`` uint8 image: a mesh with smooth shading and the
per-vertex values interpolated across the faces, or a point cloud drawn as shaded
sphere splats, with a color bar. It draws with pyvista/VTK off screen (EGL on the CPU
through Mesa's llvmpipe: Debian packages ``libegl1 libegl-mesa0 libgl1-mesa-dri``) and,
for small inputs only, falls back to matplotlib when pyvista is missing or fails.
:func:`save_png` writes an image atomically; :func:`write_html` writes a self-contained
interactive WebGL viewer that opens offline.

Camera and framing
------------------
``up`` names the model's up axis (the Stanford bunny, the cow and the horse are Y-up, the
shapes of :mod:`cchsal.synthetic` are Z-up). The "front" camera then looks along
``-Z`` for Y-up models (along ``+Y`` for Z-up ones), with the up axis vertical on screen.
A view is a name (:data:`VIEW_NAMES`) or an ``(azimuth, elevation)`` pair in degrees:
azimuth turns the camera about the up axis from the front towards the model's right
(``+X``), elevation raises it above the horizon. Projection is parallel and every panel is
framed on the points' own extent in that view, so the model fills the panel whatever its
shape, and panels of one figure compare at one scale per view.

Color scaling
--------------
``clim=None`` maps ``scalar.min()..scalar.max()`` onto the colormap; ``clim="robust"``
maps the 1st..99th percentiles (:data:`ROBUST_PERCENTILES`), so that a few extreme values
— common for saliency, whose tail is long — do not squeeze everything else into one
color; values outside are drawn in the end colors. ``clim=(lo, hi)`` fixes the range,
which is how several panels share one scale.
"""

from __future__ import annotations

import base64
import html
import json
import math
import os
import struct
import warnings
import zlib

import numpy as np

import cchsal._optional as extras
from cchsal._validate import as_faces, as_points, as_values, local_frame, one_of, positive, positive_int
from cchsal.colors import colormap
from cchsal.io import atomic_open

__all__ = [
    "render",
    "save_png",
    "write_html",
    "color_limits",
    "colormap",
    "image_size",
    "view_directions",
    "VIEW_NAMES",
    "ROBUST_PERCENTILES",
    "FALLBACK_MAX_ELEMENTS",
]

#: Named views; "front" looks at the model from +Z (Y-up) or -Y (Z-up).
VIEW_NAMES = ("front", "back", "left", "right", "top", "bottom", "iso")
#: The four views of ``views=4``, row by row in the 2x2 mosaic.
MOSAIC_VIEWS = ("front", "back", "left", "right")
#: Camera elevation of the named side views, degrees: a little from above shows the
#: top of the model as well as its silhouette.
SIDE_ELEVATION = 15.0
#: ``clim="robust"``: these percentiles of the values span the colormap.
ROBUST_PERCENTILES = (1.0, 99.0)
#: Faces (or points) above which the matplotlib fallback refuses: it has no depth buffer
#: and sorts every face in Python-level order, minutes on a large mesh.
FALLBACK_MAX_ELEMENTS = 25_000
#: Share of the image width given to the color bar column.
BAR_FRACTION = 0.17
#: Empty border around the framed model, as a fraction of the panel.
MARGIN = 0.06
UP_AXES = ("x", "y", "z")
BACKENDS = ("auto", "pyvista", "matplotlib")

_NAMED = {
    "front": (0.0, SIDE_ELEVATION),
    "right": (90.0, SIDE_ELEVATION),
    "back": (180.0, SIDE_ELEVATION),
    "left": (-90.0, SIDE_ELEVATION),
    "top": (0.0, 90.0),
    "bottom": (0.0, -90.0),
    "iso": (-35.0, 25.0),
}
# (up, front = where the front camera stands, right = screen right of the front view)
_FRAMES = {
    "y": ((0.0, 1.0, 0.0), (0.0, 0.0, 1.0), (1.0, 0.0, 0.0)),
    "z": ((0.0, 0.0, 1.0), (0.0, -1.0, 0.0), (1.0, 0.0, 0.0)),
    "x": ((1.0, 0.0, 0.0), (0.0, 0.0, 1.0), (0.0, -1.0, 0.0)),
}
_BACKGROUND = (255, 255, 255)
_PLAIN_COLOR = (0.78, 0.78, 0.80)


# --------------------------------------------------------------------------- colors

# colormap (re-exported here) lives in cchsal.colors, the one colormap of the package: PLY colors use it too


def color_limits(values, clim=None) -> tuple[float, float]:
    """The value range mapped onto the colormap.

    Parameters
    ----------
    values : (n,) float
    clim : None, "robust" or (lo, hi)
        ``None``: ``min..max``; ``"robust"``: the :data:`ROBUST_PERCENTILES` (1st..99th);
        a pair: that range, ``lo < hi``.

    Returns
    -------
    lo, hi : float
        With ``lo < hi``: a constant input gets ``value - 0.5 .. value + 0.5`` so that it
        maps to the middle of the colormap.

    Examples
    --------
    >>> color_limits([0.0, 1.0, 2.0, 100.0])
    (0.0, 100.0)
    >>> color_limits([3.0, 3.0])
    (2.5, 3.5)
    """
    values = np.asarray(values, dtype=np.float64)
    if clim is None:
        lo, hi = float(values.min()), float(values.max())
    elif isinstance(clim, str):
        one_of(clim, "clim", ("robust",))
        lo, hi = (float(v) for v in np.percentile(values, ROBUST_PERCENTILES))
    else:
        try:
            lo, hi = (float(v) for v in clim)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"clim must be None, 'robust' or a pair (lo, hi); got {clim!r}") from exc
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise ValueError(f"clim must be a finite pair with lo < hi; got ({lo}, {hi})")
        return lo, hi
    if not hi > lo:
        lo, hi = lo - 0.5, hi + 0.5
    return lo, hi


def _bar_scale(lo: float, hi: float) -> tuple[float, str]:
    """Factor for the color-bar labels and the note for its title.

    Saliency values are often around 1e-3: labels like "0.000634" overflow a narrow bar,
    so values outside [0.01, 1e4) are shown as multiples of a power of ten named in the
    title ("saliency ×1e-3").
    """
    largest = max(abs(lo), abs(hi))
    exponent = int(math.floor(math.log10(largest))) if largest > 0 else 0
    if -2 <= exponent <= 3:
        return 1.0, ""
    return 10.0**-exponent, f"\n\N{MULTIPLICATION SIGN}1e{exponent}"


def _vertex_colors(scalar, lo, hi, cmap) -> np.ndarray:
    return colormap(cmap, (scalar - lo) / (hi - lo))


# --------------------------------------------------------------------------- camera


def _frame(up: str):
    one_of(up, "up", UP_AXES)
    return tuple(np.array(v) for v in _FRAMES[up])


def _as_view(view):
    if isinstance(view, str):
        one_of(view, "view", VIEW_NAMES)
        return _NAMED[view]
    try:
        azimuth, elevation = (float(v) for v in view)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"a view must be one of {', '.join(VIEW_NAMES)} or (azimuth, elevation); got {view!r}") from exc
    if not (math.isfinite(azimuth) and -90.0 <= elevation <= 90.0):
        raise ValueError(f"a view's elevation must be in [-90, 90] degrees; got {elevation}")
    return azimuth, elevation


def _as_views(views):
    """``views`` as a list of (azimuth, elevation) and the mosaic layout (rows, cols)."""
    if isinstance(views, (int, np.integer)) and not isinstance(views, bool):
        if views == 1:
            names = ["iso"]
        elif views == 4:
            names = list(MOSAIC_VIEWS)
        else:
            raise ValueError(f"views must be 1, 4 or a list of 1 or 4 views; got {views}")
    elif isinstance(views, str) or (
        isinstance(views, (tuple, list)) and len(views) == 2 and all(isinstance(v, (int, float)) for v in views)
    ):
        names = [views]
    elif isinstance(views, (tuple, list)):
        names = list(views)
    else:
        raise TypeError(f"views must be 1, 4, a view or a list of views; got {type(views).__name__}")
    if len(names) not in (1, 4):
        raise ValueError(f"views must be 1, 4 or a list of 1 or 4 views; got a list of {len(names)}")
    layout = (1, 1) if len(names) == 1 else (2, 2)
    return [_as_view(v) for v in names], layout


def view_directions(views=1, *, up: str = "y") -> list[tuple[np.ndarray, np.ndarray]]:
    """Camera direction and screen-up vector of each view.

    Parameters
    ----------
    views : 1, 4, a view or a list of 1 or 4 views
        As in :func:`render`.
    up : {"x", "y", "z"}
        The model's up axis.

    Returns
    -------
    list of (direction, view_up)
        ``direction`` (3,) unit vector from the model's center towards the camera,
        ``view_up`` (3,) the unit vector that is vertical on screen.

    Examples
    --------
    >>> direction, view_up = view_directions("right", up="y")[0]
    >>> (direction.round(3) + 0.0).tolist(), (view_up.round(3) + 0.0).tolist()  # + 0.0: no "-0.0"
    ([0.966, 0.259, 0.0], [-0.259, 0.966, 0.0])
    """
    up_axis, front, right = _frame(up)
    result = []
    for azimuth, elevation in _as_views(views)[0]:
        a, e = math.radians(azimuth), math.radians(elevation)
        horizontal = math.cos(a) * front + math.sin(a) * right
        direction = math.cos(e) * horizontal + math.sin(e) * up_axis
        # Screen up: the up axis made orthogonal to the direction; looking straight down
        # or up it is the horizontal direction towards the front instead.
        view_up = up_axis - np.dot(up_axis, direction) * direction
        if np.linalg.norm(view_up) < 1e-9:
            view_up = -math.copysign(1.0, e) * horizontal
        result.append((direction / np.linalg.norm(direction), view_up / np.linalg.norm(view_up)))
    return result


def _camera(points, direction, view_up, aspect):
    """Parallel camera framing ``points``: focal point, position, parallel scale, screen axes."""
    screen_right = np.cross(-direction, view_up)
    u, v, w = points @ screen_right, points @ view_up, points @ direction
    u_mid, v_mid, w_mid = (u.min() + u.max()) / 2, (v.min() + v.max()) / 2, (w.min() + w.max()) / 2
    focal = u_mid * screen_right + v_mid * view_up + w_mid * direction
    half_height = max((v.max() - v.min()) / 2, (u.max() - u.min()) / 2 / aspect)
    half_height = half_height / (1.0 - 2 * MARGIN) if half_height > 0 else 1.0
    depth = max(float(w.max() - w.min()), half_height) * 4.0
    return focal, focal + depth * direction, half_height, screen_right


# --------------------------------------------------------------------------- inputs


def _inputs(points, faces, scalar):
    # VTK and the viewer's arrays are float32: a georeferenced scan (1e7) would lose all
    # detail below a unit, so both draw the local coordinates (the picture is the same)
    points, origin = local_frame(as_points(points))
    if faces is not None:
        faces = as_faces(faces, len(points))
        if len(faces) == 0:
            faces = None
    if scalar is not None:
        scalar = as_values(scalar, len(points), "scalar")
        if len(scalar) and np.ptp(scalar) == 0:
            warnings.warn(
                f"the scalar is constant ({scalar[0]:g} at every point): the picture is one colour and "
                f"the colour bar spans {scalar[0] - 0.5:g}..{scalar[0] + 0.5:g} around it; check the field",
                UserWarning,
                stacklevel=3,
            )
    return points, faces, scalar, origin


#: The largest image side render() draws (an 8192 x 8192 RGB image is 192 MiB).
MAX_IMAGE_SIDE = 8192


def image_size(size) -> tuple:
    """``size`` as (width, height) in pixels, each side 16 to :data:`MAX_IMAGE_SIDE`.

    Raises
    ------
    ValueError, TypeError
        Not a pair of integers in that range.
    """
    try:
        width, height = size
    except (TypeError, ValueError) as exc:
        raise ValueError(f"size must be a pair (width, height) in pixels; got {size!r}") from exc
    sides = positive_int(width, "size width", minimum=16), positive_int(height, "size height", minimum=16)
    for name, side in zip(("width", "height"), sides):
        if side > MAX_IMAGE_SIDE:
            raise ValueError(f"size {name} must be at most {MAX_IMAGE_SIDE} pixels; got {side}")
    return sides


def _panels(size, layout, with_bar):
    """Pixel width of the bar column and of one panel, and a panel's height."""
    width, height = size
    # A small image still needs room for the labels: at least 70 px, at most a third.
    bar = int(round(max(width * BAR_FRACTION, min(70.0, width / 3.0)))) if with_bar else 0
    rows, cols = layout
    return bar, (width - bar) / cols, height / rows


def _auto_point_size(n_points, panel_width, panel_height) -> float:
    # About half of the points face the camera and cover about half of the panel, so the
    # splat spacing is sqrt(panel area / n); a little more than that closes the gaps.
    spacing = math.sqrt(panel_width * panel_height / max(n_points, 1))
    return float(np.clip(2.0 * spacing, 2.0, 30.0))


def _bar_font(size, bar_px, bar_title) -> int:
    """Color-bar font size in pixels: about 3 % of the height, small enough that the title
    (about 0.6 em per character, longest line) fits in the bar column."""
    longest = max(len(line) for line in bar_title.split("\n"))
    fit = bar_px / (0.6 * max(longest, 5) + 0.5)
    return int(np.clip(min(size[1] * 0.03, fit), 8, 40))


# --------------------------------------------------------------------------- render


def render(
    points,
    faces=None,
    scalar=None,
    *,
    views=1,
    cmap="jet",
    clim=None,
    size=(800, 800),
    up: str = "y",
    bar_title: str = "saliency",
    show_bar: bool = True,
    point_size=None,
    edges: bool = False,
    frame=None,
    backend: str = "auto",
) -> np.ndarray:
    """Draw a mesh or a point cloud colored by a per-point value, off screen.

    Parameters
    ----------
    points, faces : (n, 3) float and (f, 3) int, optional
        A mesh, or a point cloud without faces. With faces the mesh is drawn with smooth shading and ``scalar``
        interpolated across each face; without, every point is a shaded sphere splat.
        Vertices that no face uses are not drawn.
    scalar : (n,) float, optional
        Value per point (saliency, curvature). ``None`` draws the surface in plain grey
        without a color bar.
    views : 1, 4, a view or a list of 1 or 4 views
        ``1``: one ``"iso"`` view (front, turned 35 degrees towards the model's left and
        raised 25 degrees); ``4``: a 2x2 mosaic, ``front, back`` on the top row and
        ``left, right`` below. A view is a name of :data:`VIEW_NAMES` or an
        ``(azimuth, elevation)`` pair in degrees (see the module notes).
    cmap : str or callable
        See :func:`colormap`. Default ``"jet"``, as in the paper.
    clim : None, "robust" or (lo, hi)
        See :func:`color_limits`: ``None`` is min..max, ``"robust"`` the 1st..99th
        percentiles.
    size : (int, int)
        ``(width, height)`` of the whole image in pixels, color bar included: a mosaic
        splits it into four panels, it does not grow.
    up : {"x", "y", "z"}
        The model's up axis: ``"y"`` for the shipped models, ``"z"`` for
        :mod:`cchsal.synthetic`.
    bar_title : str
        Title above the color bar.
    show_bar : bool
        Draw the color bar (only when ``scalar`` is given).
    point_size : float, optional
        Splat diameter in pixels for point clouds; default from the number of points and
        the panel size.
    edges : bool
        Draw the mesh edges too (to show the triangles of a simplified mesh).
    frame : (m, 3) float, optional
        Points whose extent the camera frames, instead of ``points``: panels of a subset
        or of a simplified copy then line up with the panel of the whole model.
    backend : {"auto", "pyvista", "matplotlib"}
        ``"auto"``: pyvista, and if it is missing or fails, the matplotlib fallback with a
        ``RuntimeWarning`` saying so, for at most :data:`FALLBACK_MAX_ELEMENTS` faces (or
        points). ``"matplotlib"`` asks for the fallback directly, without a warning.

    Returns
    -------
    image : (height, width, 3) uint8
        White background.

    Raises
    ------
    ValueError
        Bad shapes, non-finite values, faces out of range, an unknown view, backend or up
        axis, a bad ``clim`` or ``size`` (each side 16 to :data:`MAX_IMAGE_SIDE` pixels).
    ImportError
        When neither pyvista nor (for a small input) matplotlib can draw.
    RuntimeError
        When pyvista fails and the input is too large for the fallback.

    Notes
    -----
    The pyvista path needs an OpenGL context without a display: it sets
    ``VTK_DEFAULT_OPENGL_WINDOW=vtkEGLRenderWindow`` in the environment before importing
    VTK unless the variable is already set (``vtkOSOpenGLRenderWindow`` with OSMesa also
    works). The matplotlib fallback draws each face in one color (the mean of its three
    vertex colors) times a Lambert term for a light at the camera, in back-to-front
    order (painter's algorithm, no depth buffer: interpenetrating faces can come out
    wrong), and point clouds as depth-sorted dots.

    Examples
    --------
    >>> from cchsal.synthetic import sphere_mesh
    >>> points, faces = sphere_mesh(1.0, subdivisions=2)
    >>> image = render(points, faces, points[:, 2], size=(120, 100), up="z")
    >>> image.shape, image.dtype
    ((100, 120, 3), dtype('uint8'))
    """
    points, faces, scalar, origin = _inputs(points, faces, scalar)
    view_list, layout = _as_views(views)
    cameras = view_directions(views, up=up)
    size = image_size(size)
    one_of(backend, "backend", BACKENDS)
    if point_size is not None:
        point_size = positive(point_size, "point_size")
    frame = points if frame is None else as_points(frame, "frame") - origin
    limits = color_limits(scalar, clim) if scalar is not None else None
    if scalar is not None:
        colormap(cmap, np.zeros(1))  # reject a bad cmap before any drawing starts
    job = dict(
        points=points, faces=faces, scalar=scalar, cameras=cameras, layout=layout, size=size, cmap=cmap,
        limits=limits, bar_title=str(bar_title), show_bar=bool(show_bar) and scalar is not None,
        point_size=point_size, edges=bool(edges) and faces is not None, frame=frame,
    )  # fmt: skip
    if backend == "matplotlib":
        return _render_matplotlib(**job)
    try:
        return _render_pyvista(**job)
    except (ImportError, RuntimeError, OSError) as exc:
        if backend == "pyvista":
            raise
        n_elements = len(faces) if faces is not None else len(points)
        if n_elements > FALLBACK_MAX_ELEMENTS:
            raise RuntimeError(
                f"pyvista could not render ({type(exc).__name__}: {exc}), and {n_elements} "
                f"{'faces' if faces is not None else 'points'} are more than the matplotlib fallback draws "
                f"({FALLBACK_MAX_ELEMENTS}); install pyvista with an off-screen OpenGL (Debian: libegl1 "
                "libegl-mesa0 libgl1-mesa-dri)"
            ) from exc
        warnings.warn(
            f"pyvista could not render ({type(exc).__name__}: {exc}); drawn with the matplotlib fallback "
            "instead (flat-shaded faces in painter's order, no depth buffer)",
            RuntimeWarning,
            stacklevel=2,
        )
        return _render_matplotlib(**job)


def _import_pyvista():
    # VTK picks its window class when the first render window is created; EGL works
    # without a display (STACK.md). An explicit user setting wins.
    os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
    return extras.require("pyvista", "Rendering")


def _render_pyvista(
    *, points, faces, scalar, cameras, layout, size, cmap, limits, bar_title, show_bar, point_size, edges, frame
):
    pv = _import_pyvista()
    rows, cols = layout
    bar_px, panel_w, panel_h = _panels(size, layout, show_bar)
    if show_bar:
        shape = (rows, cols + 1)
        col_weights = [panel_w] * cols + [bar_px]
        groups = [(np.s_[:], cols)] if rows > 1 else None
    else:
        shape, col_weights, groups = (rows, cols), None, None
    if faces is not None:
        cells = np.hstack([np.full((len(faces), 1), 3, dtype=np.int64), faces]).ravel()
        surface = pv.PolyData(points, cells)
    else:
        surface = pv.PolyData(points)
    style = {}
    if faces is None:
        splat = point_size or _auto_point_size(len(points), panel_w, panel_h)
        style = dict(style="points", render_points_as_spheres=True, point_size=splat)
    else:
        style = dict(smooth_shading=True, show_edges=edges, edge_color=(0.15, 0.15, 0.15), line_width=0.6)
    if scalar is not None:
        table = np.empty((256, 4), dtype=np.uint8)
        table[:, :3] = np.round(colormap(cmap, np.linspace(0.0, 1.0, 256)) * 255)
        table[:, 3] = 255
        # The bar labels read the mapper's values: scale those, not just the labels.
        factor, note = _bar_scale(*limits)
        shown = (limits[0] * factor, limits[1] * factor)
        surface.point_data["scalar"] = scalar * factor
        paint = dict(
            scalars="scalar", cmap=pv.LookupTable(values=table, scalar_range=shown), clim=shown, show_scalar_bar=False,
        )  # fmt: skip
    else:
        paint = dict(color=_PLAIN_COLOR)
    plotter = pv.Plotter(
        off_screen=True, window_size=list(size), shape=shape, col_weights=col_weights, groups=groups, border=False,
    )  # fmt: skip
    try:
        actor = None
        for index, (direction, view_up) in enumerate(cameras):
            plotter.subplot(index // cols, index % cols)
            plotter.set_background("white")
            actor = plotter.add_mesh(surface, ambient=0.25, diffuse=0.75, specular=0.1, **style, **paint)
            focal, position, scale, _ = _camera(frame, direction, view_up, panel_w / panel_h)
            camera = plotter.camera
            camera.enable_parallel_projection()
            camera.focal_point = focal
            camera.position = position
            camera.up = view_up
            camera.parallel_scale = scale
            plotter.renderer.reset_camera_clipping_range()
        if show_bar:
            plotter.subplot(0, cols)
            plotter.set_background("white")
            title = bar_title + note
            font = _bar_font(size, bar_px, title)
            bar = plotter.add_scalar_bar(
                title="cchsal-bar", mapper=actor.mapper, vertical=True, color="black", fmt="%.3g",
                position_x=0.04, position_y=0.06, width=0.92, height=0.74, n_labels=5,
                unconstrained_font_size=True, title_font_size=font, label_font_size=font,
                bold=False, font_family="arial",
            )  # fmt: skip
            bar.SetBarRatio(0.22)  # the rest of the actor's width holds the labels
            # VTK sizes a bar's title for one line and lets a second one run into the top
            # label: draw the title as its own text above the bar instead.
            bar.SetTitle("")
            top = 0.06 + 0.74 + 0.9 * font / size[1]  # above the bar and its top label
            plotter.renderer.AddViewProp(_title_actor(title, font, top))
        image = plotter.screenshot(return_img=True)
    finally:
        plotter.close()
    image = np.ascontiguousarray(np.asarray(image, dtype=np.uint8)[..., :3])
    if image.shape != (size[1], size[0], 3):
        raise RuntimeError(f"pyvista returned an image of shape {image.shape}, expected {(size[1], size[0], 3)}")
    if int(image.max()) == int(image.min()):
        raise RuntimeError("pyvista returned a blank image (no working OpenGL context?)")
    return image


def _title_actor(text: str, font: int, bottom: float):
    """A centered text whose last line sits at ``bottom`` (normalized viewport height)."""
    from vtkmodules.vtkRenderingCore import vtkTextActor

    actor = vtkTextActor()
    actor.SetInput(text)
    prop = actor.GetTextProperty()
    prop.SetFontSize(font)
    prop.SetColor(0.0, 0.0, 0.0)
    prop.SetFontFamilyToArial()
    prop.SetJustificationToCentered()
    prop.SetVerticalJustificationToBottom()
    actor.GetPositionCoordinate().SetCoordinateSystemToNormalizedViewport()
    actor.GetPositionCoordinate().SetValue(0.5, bottom)
    return actor


def _render_matplotlib(
    *, points, faces, scalar, cameras, layout, size, cmap, limits, bar_title, show_bar, point_size, edges, frame
):
    matplotlib = extras.require("matplotlib", "Rendering without pyvista")
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.collections import PolyCollection
    from matplotlib.colors import ListedColormap, Normalize
    from matplotlib.figure import Figure

    width, height = size
    rows, cols = layout
    bar_px, panel_w, panel_h = _panels(size, layout, show_bar)
    dpi = 100.0
    figure = Figure(figsize=(width / dpi, height / dpi), dpi=dpi, facecolor="white")
    FigureCanvasAgg(figure)
    colors = _vertex_colors(scalar, *limits, cmap) if scalar is not None else None
    for index, (direction, view_up) in enumerate(cameras):
        row, col = divmod(index, cols)
        axes = figure.add_axes(
            (col * panel_w / width, 1.0 - (row + 1) * panel_h / height, panel_w / width, panel_h / height)
        )
        axes.set_axis_off()
        focal, _, half_height, screen_right = _camera(frame, direction, view_up, panel_w / panel_h)
        relative = points - focal
        u, v, depth = relative @ screen_right, relative @ view_up, relative @ direction
        half_width = half_height * panel_w / panel_h
        axes.set_xlim(-half_width, half_width)
        axes.set_ylim(-half_height, half_height)
        if faces is not None:
            corners = points[faces]
            normals = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
            lengths = np.linalg.norm(normals, axis=1)
            lengths[lengths == 0] = 1.0
            lambert = np.abs(normals @ direction) / lengths  # headlight, both sides lit
            base = colors[faces].mean(axis=1) if colors is not None else np.tile(_PLAIN_COLOR, (len(faces), 1))
            shade = np.clip(base * (0.25 + 0.75 * lambert)[:, None], 0.0, 1.0)
            order = np.argsort(depth[faces].mean(axis=1), kind="stable")  # far (small depth) first
            polygons = np.stack([u[faces], v[faces]], axis=-1)[order]
            # Edges in the face color hide the anti-aliasing seams between faces.
            edge_colors = (0.15, 0.15, 0.15) if edges else shade[order]
            axes.add_collection(
                PolyCollection(polygons, facecolors=shade[order], edgecolors=edge_colors, linewidths=0.3)
            )
        else:
            order = np.argsort(depth, kind="stable")
            splat = point_size or _auto_point_size(len(points), panel_w, panel_h)
            base = colors if colors is not None else np.tile(_PLAIN_COLOR, (len(points), 1))
            axes.scatter(u[order], v[order], s=(splat * 72.0 / dpi) ** 2, c=base[order], linewidths=0)
    if show_bar:
        factor, note = _bar_scale(*limits)
        title = bar_title + note
        column = bar_px / width
        bar_axes = figure.add_axes((1.0 - column * 0.8, 0.06, column * 0.2, 0.78))
        table = ListedColormap(colormap(cmap, np.linspace(0.0, 1.0, 256)))
        mappable = matplotlib.cm.ScalarMappable(norm=Normalize(limits[0] * factor, limits[1] * factor), cmap=table)
        bar = figure.colorbar(mappable, cax=bar_axes, format="%.3g")
        font = _bar_font(size, bar_px, title) * 72.0 / dpi  # points, not pixels
        bar.ax.tick_params(labelsize=font)
        # x = 1.5 bar widths from the bar's left edge is the middle of the bar column.
        bar_axes.text(1.5, 1.02, title, transform=bar_axes.transAxes, ha="center", va="bottom", fontsize=font)
    figure.canvas.draw()
    image = np.asarray(figure.canvas.buffer_rgba())[..., :3]
    # Agg rounds the canvas to whole pixels; pad or crop to the requested size exactly.
    out = np.full((height, width, 3), 255, dtype=np.uint8)
    h, w = min(height, image.shape[0]), min(width, image.shape[1])
    out[:h, :w] = image[:h, :w]
    return out


# --------------------------------------------------------------------------- PNG


def _png_bytes(image: np.ndarray) -> bytes:
    """PNG encoding of an (h, w, 3) or (h, w, 4) uint8 array: filter 0 rows, zlib, CRCs."""
    height, width, channels = image.shape
    color_type = 2 if channels == 3 else 6
    rows = np.zeros((height, 1 + width * channels), dtype=np.uint8)
    rows[:, 1:] = image.reshape(height, width * channels)

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    header = struct.pack(">IIBBBBB", width, height, 8, color_type, 0, 0, 0)
    return (
        b"\x89PNG\r\n\x1a\n"
        + chunk(b"IHDR", header)
        + chunk(b"IDAT", zlib.compress(rows.tobytes(), 6))
        + chunk(b"IEND", b"")
    )


def save_png(path, image) -> None:
    """Write an image as PNG, atomically.

    Parameters
    ----------
    path : str or os.PathLike
        Target file; its directory must exist. The bytes go to a temporary file in that
        directory, which then replaces ``path`` (``os.replace``): a reader never sees a
        half-written file, and on error ``path`` is left as it was.
    image : (h, w, 3) or (h, w, 4) uint8
        RGB or RGBA, as :func:`render` returns. A (h, w) array is written as grey RGB.

    Raises
    ------
    ValueError
        A wrong shape or dtype, or an empty image.
    cchsal.errors.InputError
        When the directory does not exist or is not writable, or ``path`` is a directory.
    """

    array = np.asarray(image)
    if array.dtype != np.uint8:
        raise ValueError(f"image must be a uint8 array; got dtype {array.dtype}")
    if array.ndim == 2:
        array = np.repeat(array[:, :, None], 3, axis=2)
    if array.ndim != 3 or array.shape[2] not in (3, 4) or array.shape[0] == 0 or array.shape[1] == 0:
        raise ValueError(f"image must have shape (h, w, 3) or (h, w, 4) with h, w >= 1; got {array.shape}")
    data = _png_bytes(np.ascontiguousarray(array))
    with atomic_open(os.fspath(path)) as handle:
        handle.write(data)


# --------------------------------------------------------------------------- HTML viewer


def _b64(array: np.ndarray) -> str:
    return base64.b64encode(np.ascontiguousarray(array).tobytes()).decode("ascii")


def write_html(
    path,
    points,
    faces=None,
    scalar=None,
    *,
    cmap="jet",
    clim=None,
    title: str = "cchsal viewer",
    bar_title: str = "saliency",
    up: str = "y",
    point_size=None,
) -> None:
    """Write a self-contained interactive viewer of a colored mesh or point cloud.

    One HTML file with a small WebGL viewer (vanilla JavaScript, no library, no network)
    and the geometry inline as base64 arrays: it opens offline in any browser with WebGL.
    Drag to orbit, wheel to zoom, double-click to reset the view.

    Parameters
    ----------
    path : str or os.PathLike
        Target file, written atomically.
    points : (n, 3) float
    faces : (f, 3) int, optional
        Triangles; without them the points are drawn as round splats (``gl.POINTS``).
    scalar : (n,) float, optional
        Value per point, mapped through ``cmap`` and ``clim`` to vertex colors (colors
        are interpolated across faces); ``None`` draws plain grey.
    cmap, clim
        As in :func:`render`.
    title : str
        Page title, also shown in the page's corner.
    bar_title : str
        Title of the color bar.
    up : {"x", "y", "z"}
        The model's up axis, vertical in the initial view.
    point_size : float, optional
        Splat size in CSS pixels for point clouds; default from the number of points.

    Raises
    ------
    ValueError, TypeError
        Bad shapes or values, an unknown ``up`` axis or colormap, ``point_size`` not > 0.
    cchsal.InputError
        The folder does not exist or cannot be written (the write is atomic).

    Notes
    -----
    The file holds float32 positions (centered on the bounding box, scaled to unit
    half-diagonal), uint8 RGB colors and uint32 triangle indices; normals are computed
    in the browser. That is about 13 bytes per vertex plus 12 per face before base64
    (x 4/3): the 35,947-vertex, 69,451-face bunny gives about 1.8 MB. On load the page
    draws once, reads the pixels back and writes ``ok <n> px`` (the number of drawn
    pixels) into the element ``#status``, or ``error: ...`` if anything failed: a headless
    browser's ``--dump-dom`` shows whether the viewer works.
    """
    points, faces, scalar, _ = _inputs(points, faces, scalar)
    one_of(up, "up", UP_AXES)
    if point_size is not None:
        point_size = positive(point_size, "point_size")
    center = (points.min(axis=0) + points.max(axis=0)) / 2.0
    half_diagonal = float(np.linalg.norm(points.max(axis=0) - points.min(axis=0))) / 2.0 or 1.0
    positions = ((points - center) / half_diagonal).astype("<f4")
    legend = None
    if scalar is not None:
        lo, hi = color_limits(scalar, clim)
        rgb = np.round(_vertex_colors(scalar, lo, hi, cmap) * 255).astype(np.uint8)
        stops = np.round(colormap(cmap, np.linspace(0.0, 1.0, 17)) * 255).astype(int)
        factor, note = _bar_scale(lo, hi)
        legend = {
            "title": str(bar_title) + note.replace("\n", " "),
            # a tick that should be 0 comes out of linspace as 1e-17: snap it
            "labels": [
                f"{0.0 if abs(value) < 1e-9 * (hi - lo) else value * factor:.3g}" for value in np.linspace(hi, lo, 5)
            ],
            "gradient": ", ".join(f"rgb({r},{g},{b})" for r, g, b in stops[::-1]),
        }
    else:
        rgb = np.tile(np.round(np.array(_PLAIN_COLOR) * 255).astype(np.uint8), (len(points), 1))
    up_axis, front, right = _frame(up)
    data = {
        "n": len(points),
        "positions": _b64(positions),
        "colors": _b64(rgb),
        "indices": _b64(faces.astype("<u4")) if faces is not None else None,
        "up": up_axis.tolist(),
        "front": front.tolist(),
        "right": right.tolist(),
        "pointSize": point_size or float(np.clip(900.0 / math.sqrt(len(points)), 1.5, 12.0)),
        "legend": legend,
    }
    page = _HTML_TEMPLATE.replace("__TITLE__", html.escape(str(title))).replace(
        "__DATA__", json.dumps(data).replace("</", "<\\/")
    )

    with atomic_open(os.fspath(path)) as handle:
        handle.write(page.encode("utf-8"))


_HTML_TEMPLATE = r"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>__TITLE__</title>
<meta name="viewport" content="width=device-width, initial-scale=1">
<style>
html, body { margin: 0; height: 100%; overflow: hidden; background: #fff; font: 14px sans-serif; }
canvas { display: block; width: 100%; height: 100%; cursor: grab; }
#title { position: absolute; left: 12px; top: 8px; color: #222; }
#status { position: absolute; left: 12px; bottom: 8px; color: #888; font-size: 11px; }
#legend { position: absolute; right: 16px; top: 50%; transform: translateY(-50%); display: flex; flex-direction: column; align-items: center; }
#legend .bar { display: flex; }
#legend .ramp { width: 18px; height: 240px; border: 1px solid #444; }
#legend .labels { display: flex; flex-direction: column; justify-content: space-between; height: 242px; margin-left: 6px; font-size: 12px; }
</style></head>
<body>
<canvas id="view"></canvas>
<div id="title">__TITLE__</div>
<div id="legend"></div>
<div id="status" data-state="loading">loading</div>
<script>
"use strict";
var DATA = __DATA__;
var statusBox = document.getElementById("status");
function report(state, text) { statusBox.dataset.state = state; statusBox.textContent = text; }
window.addEventListener("error", function (e) { report("error", "error: " + e.message); });

function decode(text, Type) {
  var raw = atob(text), bytes = new Uint8Array(raw.length);
  for (var i = 0; i < raw.length; i++) bytes[i] = raw.charCodeAt(i);
  return new Type(bytes.buffer);
}
// 4x4 column-major matrices
function perspective(fovy, aspect, near, far) {
  var f = 1 / Math.tan(fovy / 2), d = near - far;
  return [f / aspect, 0, 0, 0, 0, f, 0, 0, 0, 0, (far + near) / d, -1, 0, 0, 2 * far * near / d, 0];
}
function multiply(a, b) {
  var out = new Array(16);
  for (var c = 0; c < 4; c++) for (var r = 0; r < 4; r++) {
    var s = 0; for (var k = 0; k < 4; k++) s += a[k * 4 + r] * b[c * 4 + k]; out[c * 4 + r] = s;
  }
  return out;
}
function cross(a, b) { return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]; }

function legend() {
  var box = document.getElementById("legend"), L = DATA.legend;
  if (!L) return;
  var html = '<div>' + L.title.replace(/&/g, "&amp;").replace(/</g, "&lt;") + '</div><div class="bar">' +
    '<div class="ramp" style="background: linear-gradient(' + L.gradient + ')"></div><div class="labels">';
  for (var i = 0; i < L.labels.length; i++) html += "<span>" + L.labels[i] + "</span>";
  box.innerHTML = html + "</div></div>";
}

function main() {
  legend();
  var canvas = document.getElementById("view");
  var gl = canvas.getContext("webgl2", { preserveDrawingBuffer: true, antialias: true }) ||
           canvas.getContext("webgl", { preserveDrawingBuffer: true, antialias: true });
  if (!gl) { report("no-webgl", "this browser offers no WebGL"); return; }
  var positions = decode(DATA.positions, Float32Array), colors = decode(DATA.colors, Uint8Array);
  var mesh = DATA.indices !== null, indices = mesh ? decode(DATA.indices, Uint32Array) : null;
  var indexType = null;
  if (mesh) {
    var webgl2 = typeof WebGL2RenderingContext !== "undefined" && gl instanceof WebGL2RenderingContext;
    if (webgl2 || gl.getExtension("OES_element_index_uint")) indexType = gl.UNSIGNED_INT;
    else if (DATA.n < 65536) { indices = new Uint16Array(indices); indexType = gl.UNSIGNED_SHORT; }
    else { report("error", "error: this WebGL has no 32-bit indices"); return; }
  }
  // area-weighted vertex normals; point clouds get none and are drawn unlit
  var normals = new Float32Array(positions.length);
  if (mesh) {
    for (var f = 0; f < indices.length; f += 3) {
      var a = indices[f] * 3, b = indices[f + 1] * 3, c = indices[f + 2] * 3;
      var n = cross([positions[b] - positions[a], positions[b + 1] - positions[a + 1], positions[b + 2] - positions[a + 2]],
                    [positions[c] - positions[a], positions[c + 1] - positions[a + 1], positions[c + 2] - positions[a + 2]]);
      for (var k = 0; k < 3; k++) { normals[a + k] += n[k]; normals[b + k] += n[k]; normals[c + k] += n[k]; }
    }
  }
  var vs = "attribute vec3 aPos; attribute vec3 aNormal; attribute vec3 aColor;" +
    "uniform mat4 uProjection; uniform mat4 uView; uniform float uPointSize;" +
    "varying vec3 vColor; varying vec3 vNormal;" +
    "void main() { gl_Position = uProjection * uView * vec4(aPos, 1.0);" +
    "  vNormal = (uView * vec4(aNormal, 0.0)).xyz; vColor = aColor; gl_PointSize = uPointSize; }";
  var fs = "precision mediump float; uniform bool uLit; uniform bool uRound;" +
    "varying vec3 vColor; varying vec3 vNormal;" +
    "void main() { float shade = 1.0;" +
    "  if (uRound) { vec2 d = gl_PointCoord * 2.0 - 1.0; float r2 = dot(d, d); if (r2 > 1.0) discard; shade = 0.55 + 0.45 * sqrt(1.0 - r2); }" +
    "  if (uLit) { float l = length(vNormal) > 0.0 ? abs(normalize(vNormal).z) : 1.0; shade = 0.3 + 0.7 * l; }" +
    "  gl_FragColor = vec4(vColor * shade, 1.0); }";
  function shader(type, source) {
    var s = gl.createShader(type); gl.shaderSource(s, source); gl.compileShader(s);
    if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) throw new Error("shader: " + gl.getShaderInfoLog(s));
    return s;
  }
  var program = gl.createProgram();
  gl.attachShader(program, shader(gl.VERTEX_SHADER, vs));
  gl.attachShader(program, shader(gl.FRAGMENT_SHADER, fs));
  gl.linkProgram(program);
  if (!gl.getProgramParameter(program, gl.LINK_STATUS)) throw new Error("link: " + gl.getProgramInfoLog(program));
  gl.useProgram(program);
  function attribute(name, array, size, type, normalized) {
    var location = gl.getAttribLocation(program, name), buffer = gl.createBuffer();
    gl.bindBuffer(gl.ARRAY_BUFFER, buffer); gl.bufferData(gl.ARRAY_BUFFER, array, gl.STATIC_DRAW);
    gl.enableVertexAttribArray(location); gl.vertexAttribPointer(location, size, type, normalized, 0, 0);
  }
  attribute("aPos", positions, 3, gl.FLOAT, false);
  attribute("aNormal", normals, 3, gl.FLOAT, false);
  attribute("aColor", colors, 3, gl.UNSIGNED_BYTE, true);
  if (mesh) {
    gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, gl.createBuffer());
    gl.bufferData(gl.ELEMENT_ARRAY_BUFFER, indices, gl.STATIC_DRAW);
  }
  var u = {};
  ["uProjection", "uView", "uPointSize", "uLit", "uRound"].forEach(function (name) { u[name] = gl.getUniformLocation(program, name); });
  gl.uniform1i(u.uLit, mesh ? 1 : 0); gl.uniform1i(u.uRound, mesh ? 0 : 1);
  gl.enable(gl.DEPTH_TEST);
  gl.clearColor(1, 1, 1, 1);

  // orbit camera about the model's up axis; azimuth 0 looks from the model's front
  var up = DATA.up, front = DATA.front, right = DATA.right;
  var start = { azimuth: -0.6, elevation: 0.4, distance: 3.2 }, cam = Object.assign({}, start);
  function view() {
    var ca = Math.cos(cam.azimuth), sa = Math.sin(cam.azimuth), ce = Math.cos(cam.elevation), se = Math.sin(cam.elevation);
    var d = [0, 1, 2].map(function (i) { return ce * (ca * front[i] + sa * right[i]) + se * up[i]; });
    var x = cross(up, d), lx = Math.hypot(x[0], x[1], x[2]); x = x.map(function (v) { return v / lx; });
    var y = cross(d, x), e = d.map(function (v) { return v * cam.distance; });
    var dot = function (a, b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; };
    return [x[0], y[0], d[0], 0, x[1], y[1], d[1], 0, x[2], y[2], d[2], 0, -dot(x, e), -dot(y, e), -dot(d, e), 1];
  }
  function draw() {
    var ratio = window.devicePixelRatio || 1;
    var w = Math.max(1, Math.round(canvas.clientWidth * ratio)), h = Math.max(1, Math.round(canvas.clientHeight * ratio));
    if (canvas.width !== w || canvas.height !== h) { canvas.width = w; canvas.height = h; }
    gl.viewport(0, 0, w, h);
    gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
    gl.uniformMatrix4fv(u.uProjection, false, perspective(0.6, w / h, 0.05, 20));
    gl.uniformMatrix4fv(u.uView, false, view());
    gl.uniform1f(u.uPointSize, DATA.pointSize * ratio * 3.2 / cam.distance);
    if (mesh) gl.drawElements(gl.TRIANGLES, indices.length, indexType, 0);
    else gl.drawArrays(gl.POINTS, 0, DATA.n);
  }
  var drag = null;
  canvas.addEventListener("mousedown", function (e) { drag = [e.clientX, e.clientY]; canvas.style.cursor = "grabbing"; });
  window.addEventListener("mouseup", function () { drag = null; canvas.style.cursor = "grab"; });
  window.addEventListener("mousemove", function (e) {
    if (!drag) return;
    cam.azimuth -= (e.clientX - drag[0]) * 0.01;
    cam.elevation = Math.max(-1.55, Math.min(1.55, cam.elevation + (e.clientY - drag[1]) * 0.01));
    drag = [e.clientX, e.clientY]; draw();
  });
  canvas.addEventListener("wheel", function (e) {
    e.preventDefault();
    cam.distance = Math.max(0.3, Math.min(15, cam.distance * Math.exp(e.deltaY * 0.001))); draw();
  }, { passive: false });
  canvas.addEventListener("dblclick", function () { cam = Object.assign({}, start); draw(); });
  window.addEventListener("resize", draw);
  draw();
  var w = canvas.width, h = canvas.height, pixels = new Uint8Array(w * h * 4), drawn = 0;
  gl.readPixels(0, 0, w, h, gl.RGBA, gl.UNSIGNED_BYTE, pixels);
  for (var p = 0; p < pixels.length; p += 4) if (pixels[p] < 250 || pixels[p + 1] < 250 || pixels[p + 2] < 250) drawn++;
  var glError = gl.getError();
  if (glError !== gl.NO_ERROR) report("error", "error: WebGL error " + glError);
  else report(drawn > 0 ? "ok" : "empty", (drawn > 0 ? "ok " : "empty ") + drawn + " px");
}
try { main(); } catch (e) { report("error", "error: " + e.message); }
</script>
</body></html>
"""

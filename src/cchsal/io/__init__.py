"""Reading and writing meshes and point clouds, with per-vertex results that line up with the file.

Formats read by :func:`read` (dispatch by file suffix, one module per format):

========================  ======================================================================
suffix                    what is read
========================  ======================================================================
``.obj``                  ``v`` and ``f`` lines (``f a``, ``a/b``, ``a//c``, ``a/b/c``, negative
                          indices, polygons fanned); ``v x y z r g b`` colors kept
``.ply``                  ASCII, binary little and big endian; ``face`` lists named
                          ``vertex_indices`` or ``vertex_index`` (polygons fanned) and
                          ``tristrips`` (``-1`` restarts, alternating winding); a vertex-only
                          file is a point cloud; every other vertex property is kept
``.off``                  OFF, COFF, NOFF, CNOFF (ASCII)
``.stl``                  ASCII and binary; vertices merged (see below)
``.xyz .pts .txt .csv``   columns split by whitespace, commas or semicolons, x y z first; one
                          header line of names is skipped (names the extra columns), a PTS
                          count line is checked against the rows that follow
``.npy``                  an ``(n, 3)`` or ``(n, >=3)`` numeric array
``.las .laz``             through laspy (the ``[las]`` extra); every point dimension is kept
========================  ======================================================================

Vertex alignment
----------------
A per-vertex result (curvature, saliency) is only useful if the user can put it back on
the vertices of *their* file. So the readers here return the file's vertex list exactly as
written: same count, same order, unreferenced vertices included (the Stanford bunny has
35,947 vertices, 1,113 of which no face uses; trimesh would return 34,834), and OBJ
vertices are never split at texture or normal seams. The exception is STL, which has no
shared vertices at all (three corners per facet): its corners are merged by exact
coordinate equality, in order of first appearance, and per-vertex results refer to those
merged vertices. Triangles of a ``tristrips`` element that repeat a vertex are the
strip's stitching, not surface, and are dropped; degenerate faces of a face list are kept
as written (:func:`mesh_problems` counts them).

Every problem with an input file raises :class:`cchsal.errors.InputError` with one line
naming the file and the problem.

Writing
-------
:func:`write_ply` (faces, a float32 ``quality`` property that MeshLab and CloudCompare
show as a scalar field, and ``red green blue`` from a colormap of it), :func:`write_scalar`
(``.npy`` or ``.csv``), :func:`write_las` (LAS/LAZ with float32 extra dimensions, keeping a
template's header and point records), the mesh writers :func:`write_obj`, :func:`write_off`
and :func:`write_stl` (binary, float32), and :func:`write` (dispatch by suffix): every mesh
format read is written too (:data:`MESH_SUFFIXES`). Every write
is atomic: the data go to a temporary file in the target's directory, which replaces the
target only once it is complete; on any error the temporary file is removed and an
existing target is left as it was.

Layout
------
``cchsal.io`` is a package; every name above is importable from ``cchsal.io`` itself.

=====================  ==================================================================
module                 what it holds
=====================  ==================================================================
``io.surface``         :class:`Surface`, :func:`mesh_problems`
``io.formats``         :func:`read` and :func:`write`: dispatch by suffix
``io.obj`` ``io.off``  one reader per format
``io.stl``
``io.ply``             PLY reader, :func:`write_ply`, the vertex block memory-mapped
``io.columns``         XYZ/PTS/TXT/CSV reader, text rows, :func:`write_scalar`
``io.npy``             ``.npy`` reader (header checked first), memory mapping,
                       :func:`read_values` (one value per point)
``io.las``             LAS/LAZ reader, :func:`las_header`, and the one LAS writer:
                       :func:`open_las_writer` (chunk by chunk) under :func:`write_las`
``io.streaming``       :func:`read_points_mmap`
``io.atomic``          :func:`atomic_open` and :func:`atomic_path`, the one atomic writer
``io._common``         what the format modules share (the parsed result, the error)
=====================  ==================================================================

Colors come from :mod:`cchsal.colors`, the one colormap of the package (``jet`` is
re-exported here).

Out-of-core helpers
-------------------
:func:`read_points_mmap` maps the coordinates of a ``.npy`` file or of the vertex block
of a binary PLY without reading them into memory.
"""

from cchsal.colors import jet
from cchsal.io._common import check_input_file
from cchsal.io.atomic import atomic_open, atomic_path
from cchsal.io.formats import MESH_SUFFIXES, READ_SUFFIXES, WRITE_SUFFIXES, read, write
from cchsal.io.obj import write_obj
from cchsal.io.off import write_off
from cchsal.io.stl import write_stl
from cchsal.io.npy import read_values
from cchsal.io.las import las_header, las_scale, new_las_header, open_las_writer, write_las
from cchsal.io.columns import write_scalar
from cchsal.io.ply import write_ply
from cchsal.io.streaming import read_points_mmap
from cchsal.io.surface import Surface, mesh_problems

__all__ = [
    "Surface",
    "read",
    "mesh_problems",
    "write",
    "write_ply",
    "write_scalar",
    "read_values",
    "write_las",
    "open_las_writer",
    "new_las_header",
    "las_scale",
    "read_points_mmap",
    "las_header",
    "atomic_open",
    "atomic_path",
    "jet",
    "READ_SUFFIXES",
    "WRITE_SUFFIXES",
    "MESH_SUFFIXES",
    "write_obj",
    "write_off",
    "write_stl",
    "check_input_file",
]

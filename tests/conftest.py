"""Shared test set-up.

pymeshlab ships its own, older libtbb; once it is loaded, numba's default choice of the
TBB threading layer fails its version check and warns (an error under
``filterwarnings = error``). OpenMP is what numba uses here anyway, so ask for it first.
pytest imports numba before this file runs (pyproject's filterwarnings names a numba
warning), so the environment variable alone comes too late: set numba's config too,
which numba reads when it first starts its threads.
"""

import os

os.environ.setdefault("NUMBA_THREADING_LAYER_PRIORITY", "omp workqueue tbb")

import numba  # noqa: E402

numba.config.THREADING_LAYER_PRIORITY = os.environ["NUMBA_THREADING_LAYER_PRIORITY"].split()

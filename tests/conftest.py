"""Shared test set-up.

pymeshlab ships its own, older libtbb; once it is loaded, numba's default choice of the
TBB threading layer fails its version check and warns (an error under
``filterwarnings = error``). OpenMP is what numba uses here anyway, so ask for it first.
This must run before numba is imported, hence here.
"""

import os

os.environ.setdefault("NUMBA_THREADING_LAYER_PRIORITY", "omp workqueue tbb")

"""What sphinx-gallery runs before and after each gallery script (``reset_modules`` in docs/conf.py)."""

import warnings

_saved: list = []


def strict_warnings(gallery_conf, fname, when):
    """While a script runs, a warning is an error, as under the test suite's ``filterwarnings
    = error``; afterwards the build's own filters are back."""
    if when == "after":
        if _saved:
            warnings.filters[:] = _saved.pop()
        return
    _saved.append(list(warnings.filters))
    warnings.simplefilter("error")
    warnings.filterwarnings("ignore", module="sphinx_gallery")
    try:
        from numba import NumbaPerformanceWarning
    except ImportError:  # pragma: no cover - numba is a dependency
        return
    warnings.filterwarnings("ignore", category=NumbaPerformanceWarning)

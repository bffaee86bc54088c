"""Paper Table 1 into benchmarks/log/table1.md: the package's :mod:`cchsal.experiments.table1`.

    .venv/bin/python benchmarks/table1.py [--repeats 3] [--out benchmarks/log/table1.md] [--only bunny-10k ...]

What is measured and how: the docstring of ``cchsal.experiments.table1``.
"""

import sys
from pathlib import Path

from cchsal.experiments.table1 import main

if __name__ == "__main__":
    log = Path(__file__).resolve().parents[1] / "benchmarks" / "log" / "table1.md"
    sys.exit(main(default_out=log, prog=".venv/bin/python benchmarks/table1.py"))

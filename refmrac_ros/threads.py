"""One BLAS thread per process for the package's own programs (imported first by ``cli`` and ``nodes``).

The matrices here have at most a few dozen rows, where a BLAS thread pool
never helps, but its threads spin after each call: in a sweep on these
2 cores they took a tenth of the CPU from the other worker (measured with
``perf``). The limit is a default (``setdefault``): a user's own setting
wins, and it acts only when imported before numpy, as the entry points are.
"""

from __future__ import annotations

import os

for _name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_name, "1")

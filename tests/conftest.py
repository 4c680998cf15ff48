"""Suite-wide settings, applied before the test workers start (they inherit the environment).

The suite runs on two pytest-xdist workers (pyproject's addopts): a BLAS that also starts a thread per core
in each worker oversubscribes the cores, and its spinning threads make small dense operations (a 3x3 ``expm``)
a hundred times slower on a loaded machine. One BLAS thread per worker, unless the caller set it explicitly
(``OPENBLAS_CORETYPE`` and every other setting of the machine are left alone).
"""

import os

for _variable in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_variable, "1")

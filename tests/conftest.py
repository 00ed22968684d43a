"""Test-wide setup: imported by pytest before any test module."""

import os

# Before numpy loads, as the entry points do: BLAS threads only contend on our tiny matrices, and on a loaded
# machine they make a step several times slower.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

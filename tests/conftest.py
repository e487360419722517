import os
import sys

# One OpenBLAS thread, set before numpy loads OpenBLAS (so only if no plugin imported numpy first;
# inherited by the subprocesses tests start). The suite's LAPACK calls are small (SVDs and QRs of
# regressors and Jacobians, a few hundred rows), and with two OpenBLAS threads on a 2-core host that
# other processes share they slow down many times over: measured, scipy's SVD inside least_squares
# 9x, tests/test_identification.py 37 s instead of 16 s, the identification part of `robodyn demo`
# 74 s instead of 7 s. On an idle host both settings take the same time. A caller's own
# OPENBLAS_NUM_THREADS wins.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

sys.path.insert(0, os.path.dirname(__file__))

from hypothesis import settings  # noqa: E402

settings.register_profile("robodyn", max_examples=40, deadline=None)
settings.load_profile("robodyn")


@pytest.fixture
def rng():
    return np.random.default_rng(12345)

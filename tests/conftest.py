import os
import sys

import numpy as np
import pytest

sys.path.insert(0, os.path.dirname(__file__))

from hypothesis import settings  # noqa: E402

settings.register_profile("robodyn", max_examples=40, deadline=None)
settings.load_profile("robodyn")


@pytest.fixture
def rng():
    return np.random.default_rng(12345)

"""Test-session settings shared by every test module."""

import matplotlib
import pytest
from threadpoolctl import threadpool_limits

matplotlib.use("Agg")  # the library leaves the backend to its caller; tests draw to files only


@pytest.fixture(autouse=True, scope="session")
def _single_threaded_blas():
    """One BLAS thread: the regressions here are small, and threaded BLAS on a busy 2-core machine
    made them about 20 times slower (measured on the baselines' tests)."""
    with threadpool_limits(limits=1, user_api="blas"):
        yield

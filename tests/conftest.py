import numpy as np
import pytest
from hypothesis import HealthCheck, settings

# derandomize: every run (CI's included) draws the same examples, so a failure is reproducible and no run is
# luckier than another; explore new draws with --hypothesis-seed=N or a profile of your own
settings.register_profile("dpdesign", deadline=None, max_examples=25, derandomize=True,
                          suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("dpdesign")


@pytest.fixture
def rng():
    return np.random.default_rng(20261213)

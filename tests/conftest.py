import numpy as np
import pytest
from hypothesis import HealthCheck, settings

settings.register_profile("dpdesign", deadline=None, max_examples=25, suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("dpdesign")


@pytest.fixture
def rng():
    return np.random.default_rng(20261213)

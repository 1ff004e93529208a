import numpy as np
import pytest

import r4pin


@pytest.fixture(scope="session")
def params():
    return r4pin.R4Params()


@pytest.fixture
def rng():
    return np.random.default_rng(20261213)


def workspace_points(rng, n, radius=0.3, z=(-0.6, -0.5)):
    """Uniform samples of the paper's workspace cylinder (radius 0.3 m, 0.1 m high)."""
    r = radius * np.sqrt(rng.uniform(0, 1, n))
    phi = rng.uniform(0, 2 * np.pi, n)
    return np.column_stack([r * np.cos(phi), r * np.sin(phi), rng.uniform(*z, n)])

import io

import numpy as np
import pytest
import yourdfpy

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


def load_with_yourdfpy(source, validate=True):
    """A URDF (a path, or the text itself) read by yourdfpy, the independent parser (and validated)."""
    stream = str(source) if not isinstance(source, str) or not source.lstrip().startswith("<") else io.StringIO(source)
    robot = yourdfpy.URDF.load(stream, load_meshes=False, build_collision_scene_graph=False)
    if validate:
        assert robot.validate()
    return robot

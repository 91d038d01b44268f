"""What every test shares: where the project is, and the environment of the subprocesses
(`crater`, `mpirun`) that the tests start."""
import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SCENES = ROOT / "scenes"


def pytest_configure(config):
    # `python -m coupling` and mpirun ranks started by tests import this checkout
    path = os.environ.get("PYTHONPATH")
    os.environ["PYTHONPATH"] = str(ROOT) + (os.pathsep + path if path else "")


def pytest_generate_tests(metafunc):
    """A test taking `shipped_scene` runs once for each scene in scenes/."""
    if "shipped_scene" in metafunc.fixturenames:
        paths = sorted(SCENES.glob("*.toml"))
        metafunc.parametrize("shipped_scene", [str(p) for p in paths],
                             ids=[p.name for p in paths])


@pytest.fixture
def repo_root():
    """The checkout's top folder (Path)."""
    return ROOT


@pytest.fixture
def scene_path():
    """fn(name) -> the path (str) of scenes/NAME.toml."""
    return lambda name: str(SCENES / f"{name}.toml")


@pytest.fixture
def mpi_env():
    """The environment for `mpirun` from a test: Open MPI allowed as root (CI runs as
    root), oversubscription allowed, one numba thread per rank."""
    return {**os.environ, "OMPI_ALLOW_RUN_AS_ROOT": "1", "OMPI_ALLOW_RUN_AS_ROOT_CONFIRM": "1",
            "OMPI_MCA_rmaps_base_oversubscribe": "1", "NUMBA_NUM_THREADS": "1"}

"""Shared fixtures: seeded generators and the paper's arms."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from vanet.arms import Link, PlanarArm

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs"

TABLE1 = [
    Link(0.8, 1.0, 0.4, 0.053333),
    Link(1.5, 1.2, 0.75, 0.225),
    Link(0.5, 0.5, 0.25, 0.0104166),
]
TABLE2 = [Link(0.4, 1.0, 0.2, 0.013333) for _ in range(5)]


@pytest.fixture(scope="module", autouse=True)
def one_thread():
    """Small tensors: two intra-op threads on a shared 2-core machine only contend."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


@pytest.fixture
def gen() -> torch.Generator:
    """A seeded torch generator."""
    return torch.Generator().manual_seed(1997)


@pytest.fixture
def planar5() -> PlanarArm:
    """The paper's 5-link arm (Fig. 1, Table II): 0.4 m links, |θ| <= π."""
    return PlanarArm(TABLE2, name="planar5")


@pytest.fixture
def planar3() -> PlanarArm:
    """The 3-link arm of Table I."""
    return PlanarArm(TABLE1, name="planar3_table1")


@pytest.fixture(scope="session", autouse=True)
def kernel_cache(tmp_path_factory) -> Path:
    """One temporary kernel cache for the whole run (``VANET_CACHE_DIR``), shared by every test.

    Tests never read or write the user's cache; a kernel compiled by one test is loaded by the next.
    """
    from vanet.kernels.cache import ENV

    path = tmp_path_factory.mktemp("kernels")
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv(ENV, str(path))
        yield path

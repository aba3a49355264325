"""Shared fixtures: seeded generators and the paper's arms."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from vanet.app.cli import main
from vanet.app.config import ArmConfig, load_config
from vanet.arms import Link, PlanarArm
from vanet.arms.chain import ChainArm

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs"


def tree(root: Path, skip: Path | None = None) -> dict[str, bytes | None]:
    """Every entry under ``root`` (but ``skip``): file -> its bytes, directory -> None.

    Symbolic links are entries of their own (their target is not followed).
    """
    found: dict[str, bytes | None] = {}
    for path in sorted(root.rglob("*")):
        if skip is not None and (path == skip or skip in path.parents):
            continue
        rel = str(path.relative_to(root))
        if path.is_symlink():
            found[rel] = f"-> {path.readlink()}".encode()
        else:
            found[rel] = None if path.is_dir() else path.read_bytes()
    return found


@pytest.fixture
def home(tmp_path, monkeypatch) -> Path:
    """A user's working directory (the current one) with files of their own."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "thesis").mkdir()
    (tmp_path / "thesis" / "thesis.tex").write_text("\\documentclass{article}\n")
    (tmp_path / "notes.txt").write_text("do not lose me\n")
    return tmp_path


def refused(argv: list[str], capsys) -> str:
    """Run ``vanet argv``; assert exit status 2 and one line on stderr; return that line."""
    assert main(argv) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1, err
    assert err[0].startswith("vanet: error: ")
    return err[0]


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


@pytest.fixture(scope="session")
def iiwa_pose() -> ChainArm:
    """The iiwa14 with pose task coordinates (x, y, z, φ), l = 6, from its shipped arm config."""
    arm = load_config(CONFIGS / "arms" / "iiwa14_pose.yaml", ArmConfig).build()
    assert isinstance(arm, ChainArm) and arm.orientation and not arm.planar
    return arm


@pytest.fixture
def own_cache(tmp_path, monkeypatch) -> Path:
    """An empty kernel cache of this test alone, in-process memo included (the session's cache
    holds what earlier tests compiled)."""
    from vanet.kernels import cache

    path = tmp_path / "kernels"
    monkeypatch.setenv(cache.ENV, str(path))
    monkeypatch.setattr(cache, "_MEMO", {})
    return path

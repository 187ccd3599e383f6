"""Shared fixtures of the rispa Python suite.

Run from the repository root, in a virtual environment where ``pip install .``
was done::

    python -m pytest tests/python

The fixtures build the paper's scenarios once per session (they are
deterministic) and give each test a fresh temporary directory for files.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable

import numpy as np
import pytest

import rispa
from support import FULL_CLOSURE, PAPER_STEPS, read_foreign


def pytest_report_header(config: pytest.Config) -> str:
    return f"rispa {rispa.__version__} from {Path(rispa.__file__).parent}"


@pytest.fixture
def rng() -> np.random.Generator:
    """A seeded generator, fresh for every test."""
    return np.random.default_rng(20240611)


@pytest.fixture(scope="session")
def ring() -> rispa.Ring:
    """The paper's ring: five identical SPAs, default parameters."""
    return rispa.Ring(spas=5)


@pytest.fixture(scope="session")
def steps() -> dict[float, rispa.Trajectory]:
    """The paper's three symmetric steps, 10 s at 20 Hz each."""
    return {target: rispa.generate_symmetric(target) for target in PAPER_STEPS}


@pytest.fixture(scope="session")
def full_closure() -> rispa.Trajectory:
    return rispa.generate_asymmetric(list(FULL_CLOSURE))


@pytest.fixture(scope="session")
def wave() -> rispa.Trajectory:
    """Three cycles of the stomach wave: 0.2 → 0.6 occlusion at 3 cycles/min (60 s)."""
    return rispa.generate_peristaltic(0.6, frequency_cpm=3, cycles=3, baseline=0.2)


@pytest.fixture(scope="session")
def sym80_file(tmp_path_factory: pytest.TempPathFactory, steps) -> Path:
    """The 80 % step written to an MCAP file at a fixed start time."""
    path = tmp_path_factory.mktemp("mcap") / "sym80.mcap"
    written = steps[0.8].write(path, start_time_ns=1_700_000_000_123_456_789)
    assert Path(written) == path
    return path


@pytest.fixture(scope="session")
def foreign() -> Callable[[Path], dict[str, Any]]:
    """:func:`read_foreign` as a fixture."""
    return read_foreign

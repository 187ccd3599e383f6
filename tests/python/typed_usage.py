"""Typed use of the package, checked by ``mypy --strict`` (scripts/test.sh).

Not a test module (pytest collects ``test_*.py``): it is only type-checked,
so a stub that drifts from how the API is used fails CI. Run it too, if you
like: ``python tests/python/typed_usage.py``.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

import rispa


def riccati() -> float:
    ring = rispa.Ring(spas=3)
    K, S, E = rispa.lqr(ring.A, ring.B, np.eye(ring.nstates), np.eye(ring.ninputs))
    K2, S2, E2 = rispa.lqr(ring, np.eye(6), np.eye(3))
    X, L, G = rispa.care(ring.A, ring.B, np.eye(6), np.eye(3))
    Xd, Ld, Gd = rispa.dare(np.eye(2) * 0.5, np.eye(2), np.eye(2), np.eye(2))
    Kd, Sd, Ed = rispa.dlqr(np.eye(2) * 0.5, np.eye(2), np.eye(2), np.eye(2))
    P: npt.NDArray[np.float64] = rispa.lyap(np.diag([-1.0, -2.0]), np.eye(2))
    worst: float = float(np.max(E.real)) + float(np.max(Ed.real)) + float(P[0, 0])
    return worst + float(np.abs(K - K2).max() + np.abs(S - S2).max() + np.abs(X).max())


def generate() -> rispa.Trajectory:
    options = rispa.GenerateOptions(spas=3, duration_secs=1.0, rate_hz=20.0)
    faster: rispa.GenerateOptions = options.replace(rate_hz=40.0, controller="lqr")
    assert options != faster and options.to_dict()["spas"] == 3
    run = rispa.generate_symmetric(0.6, options=options)
    rispa.generate_asymmetric([0.6, 0.5, 0.4], options={"duration_secs": 1.0})
    rispa.generate_peristaltic(0.6, cycles=0.5, options=faster, seed=1)
    custom = rispa.generate_custom([0.0, 1.0], [[0.3, 0.3, 0.3], [0.6, 0.5, 0.4]], duration_secs=1.0)
    rows: npt.NDArray[np.float64] = custom.occlusion
    assert rows.shape == run.occlusion.shape == (21, 3)
    return run


def files(run: rispa.Trajectory) -> int:
    data: bytes = run.to_bytes()
    recording = rispa.read(data)
    again = rispa.Trajectory.from_arrays(run.time_secs, run.reference_occlusion, run.pressure_kpa, rate_hz=20.0)
    n: int = len(again) + (recording.n_spas or 0)
    return n


def rig() -> rispa.ReplayResult:
    mock = rispa.MockRig(spas=2, seed=1)
    assert mock.spas == 2
    import tempfile
    from pathlib import Path

    folder = Path(tempfile.mkdtemp())
    path = rispa.generate_symmetric(0.5, spas=2, duration_secs=0.5).write(folder / "t.mcap")
    assert path is not None
    report: rispa.ReplayResult = rispa.replay(path, folder / "r.mcap", rig=mock)
    return report


if __name__ == "__main__":
    print(riccati(), files(generate()), rig().status)

#!/usr/bin/env python3
"""Time rispa's simulation engine against the NumPy loop an analyst would write.

The peer (``numpy_step``): take ``scipy.linalg.expm`` of the augmented matrix
``[[A, B, w], [0, 0, 0]]·dt`` once for the 50 ms control period, then per tick
``x ← Ad x + Bd clamp(u_ff − K(x − x_d)) + wd`` — the paper's symmetric 80 %
step on the default ring, from rest at −80 kPa, 10 s at 20 Hz. K is rispa's own
LQR gain (given to the peer, so both compute the same trajectory); the peer's
time covers the exponential and the loop, rispa's the whole
``rispa.generate_symmetric(0.8)`` call (LQR design, exact simulation, clamp
events, metadata). Both run in this one process with single-threaded BLAS;
the trajectories are compared sample by sample.

The whole-process timings (``rispa generate symmetric``) use the release
binary, median of repeated runs, for 5, 1000 and 10 000 SPAs, decoupled and
coupled (``coupling_stiffness_n_per_m = 200``).

Writes the "Simulation engine" section of ``BENCHMARKS.md`` (between its
markers, the rest of the file untouched)::

    cargo build --release -p rispa-cli
    .venv/bin/python scripts/bench_engine.py
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "BLIS_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import datetime  # noqa: E402
import platform  # noqa: E402
import statistics  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import scipy  # noqa: E402
import scipy.linalg as sla  # noqa: E402

import rispa  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
START = "<!-- engine:start -->"
END = "<!-- engine:end -->"


def numpy_step(ring: rispa.Ring, gain: np.ndarray, occlusion: float, rate_hz: float, duration_secs: float) -> np.ndarray:
    """The analyst's loop: exact ZOH of the linear ring, clamped LQR, returns q (mm) per sample."""
    a, b, w = ring.A, ring.B, ring.drift
    n = ring.n_spas
    dt = 1.0 / rate_hz
    aug = np.zeros((3 * n + 1, 3 * n + 1))
    aug[: 2 * n, : 2 * n] = a
    aug[: 2 * n, 2 * n : 3 * n] = b
    aug[: 2 * n, 3 * n] = w
    e = sla.expm(aug * dt)
    ad, bd, wd = e[: 2 * n, : 2 * n], e[: 2 * n, 2 * n : 3 * n], e[: 2 * n, 3 * n]
    low, high = (p * 1e3 for p in ring.pressure_range_kpa)
    r0 = ring.lumen_radius_mm * 1e-3
    x_d = np.concatenate([np.full(n, occlusion * r0), np.zeros(n)])
    u_ff = ring.hold_pressure_kpa(occlusion) * 1e3
    x = np.concatenate([ring.static_occlusion(low * 1e-3) * r0, np.zeros(n)])
    steps = int(round(duration_secs * rate_hz))
    out = np.empty((steps + 1, n))
    for k in range(steps + 1):
        out[k] = x[:n] * 1e3
        u = np.clip(u_ff - gain @ (x - x_d), low, high)
        x = ad @ x + bd @ u + wd
    return out


def best_of(fn, repeats: int) -> tuple[float, float, object]:
    """Median and minimum time of `fn` over `repeats` calls after a warm-up (s), and its last result."""
    result = fn()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times), min(times), result


def process_median_secs(args: list[str], repeats: int) -> tuple[float, float, float]:
    """Median, min and max wall time of the CLI run `args` over `repeats` runs (s)."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        subprocess.run(args, check=True, capture_output=True)
        times.append(time.perf_counter() - start)
    return statistics.median(times), min(times), max(times)


def section(lines: list[str]) -> str:
    return START + "\n" + "\n".join(lines).rstrip() + "\n" + END


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(ROOT / "BENCHMARKS.md"))
    parser.add_argument("--repeats", type=int, default=50)
    parser.add_argument("--cli", default=str(ROOT / "target" / "release" / "rispa"))
    args = parser.parse_args()

    ring = rispa.Ring()
    gain, _, _ = ring.lqr()
    numpy_median, numpy_min, reference = best_of(lambda: numpy_step(ring, gain, 0.8, 20.0, 10.0), args.repeats)
    rispa_median, rispa_min, run = best_of(lambda: rispa.generate_symmetric(0.8), args.repeats)
    difference_mm = float(np.max(np.abs(run.displacement_mm - reference)))

    lines = [
        "## Simulation engine: rispa against NumPy, and whole-process times",
        "",
        f"Made by `scripts/bench_engine.py` on {datetime.date.today().isoformat()}, all in one run:",
        "",
        "```",
        "cargo build --release -p rispa-cli && .venv/bin/python scripts/bench_engine.py",
        "```",
        "",
        f"- machine: {platform.processor() or platform.machine()}, {os.cpu_count()} CPU(s); {platform.platform()}",
        f"- Python {platform.python_version()}, numpy {np.__version__}, scipy {scipy.__version__}, rispa {rispa.__version__}; BLAS threads forced to 1",
        "",
        "The paper's symmetric 80 % step (5 SPAs, 10 s at 20 Hz, from rest at −80 kPa). The NumPy peer",
        "is the exact zero-order-hold loop (`scipy.linalg.expm` of `[[A, B, w], [0, 0, 0]]·dt`, then",
        "`x ← Ad x + Bd clamp(u_ff − K(x − x_d)) + wd`), timed from the exponential to the last tick;",
        "rispa's time is the whole `rispa.generate_symmetric(0.8)` call (LQR design, simulation, events,",
        f"metadata). {args.repeats} calls each after a warm-up; *× rispa* is the peer's median over rispa's.",
        "",
        "| what | median | min | × rispa |",
        "| --- | ---: | ---: | ---: |",
        f"| rispa.generate_symmetric(0.8) | {rispa_median * 1e3:.3f} ms | {rispa_min * 1e3:.3f} ms | |",
        f"| NumPy expm loop (same trajectory) | {numpy_median * 1e3:.3f} ms | {numpy_min * 1e3:.3f} ms | {numpy_median / rispa_median:.2f} |",
        "",
        f"Largest difference between the two trajectories: {difference_mm:.2e} mm.",
        "",
    ]

    cli = Path(args.cli)
    if cli.is_file():
        with tempfile.TemporaryDirectory() as tmp:
            coupled = Path(tmp) / "coupled.toml"
            coupled.write_text("[ring]\ncoupling_stiffness_n_per_m = 200.0\n")
            out = str(Path(tmp) / "f.mcap")
            rows = []
            for spas, params, repeats in [(5, None, 20), (1000, None, 5), (1000, coupled, 5), (10000, None, 3), (10000, coupled, 3)]:
                command = [str(cli), "generate", "symmetric", "--occlusion", "0.8", "--spas", str(spas), "-o", out]
                if params:
                    command += ["--params", str(params)]
                median, low, high = process_median_secs(command, repeats)
                rows.append((spas, "coupled ring" if params else "decoupled", repeats, median, low, high))
        lines += [
            "Whole process, `rispa generate symmetric --occlusion 0.8 --spas N -o f.mcap` (release build,",
            "file written; wall time over the runs):",
            "",
            "| SPAs | ring | runs | median | min | max |",
            "| ---: | --- | ---: | ---: | ---: | ---: |",
        ]
        lines += [f"| {s} | {kind} | {r} | {m * 1e3:.1f} ms | {lo * 1e3:.1f} ms | {hi * 1e3:.1f} ms |" for s, kind, r, m, lo, hi in rows]
        by = {(s, k): m for s, k, _, m, _, _ in rows}
        lines += [
            "",
            f"Scaling: time(10 000) / time(1 000) = {by[(10000, 'decoupled')] / by[(1000, 'decoupled')]:.1f} decoupled, "
            f"{by[(10000, 'coupled ring')] / by[(1000, 'coupled ring')]:.1f} coupled.",
        ]
    else:
        lines += [f"(No release CLI at {cli}: build it for the whole-process rows.)"]

    target = Path(args.out)
    text = target.read_text() if target.exists() else ""
    block = section(lines)
    if START in text and END in text:
        before, rest = text.split(START, 1)
        after = rest.split(END, 1)[1]
        text = before + block + after
    else:
        text = text.rstrip() + "\n\n" + block + "\n"
    target.write_text(text)
    print(block)
    return 0


if __name__ == "__main__":
    sys.exit(main())

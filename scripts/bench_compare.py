#!/usr/bin/env python3
"""Time rispa's Riccati solvers against SciPy and python-control in one run.

Every solver gets the same matrices, is timed in this one process with
single-threaded BLAS, and its answer X is checked with the same relative
residual (formulas below). The table goes to ``BENCHMARKS.md`` (or ``--out``).

Problems
--------
ring
    The paper's ring of n/2 identical mass-spring-damper SPAs (``rispa.Ring``
    with its Bryson weights). rispa finds the decoupled structure and solves
    one 2-state block; the peers solve the dense problem.
ring-rotated
    The same ring in random orthonormal coordinates (A' = UᵀAU, B' = UᵀB,
    Q' = UᵀQU, seeded): same spectrum, no structure, so every solver —
    rispa included — takes its dense path.
random
    A with N(0, 1/n) entries, m = max(1, n/5) inputs, Q = CᵀC + 0.1 I,
    R = DᵀD + 0.5 I (seeded).
DARE problems are the zero-order-hold discretisations of the above at 1 kHz
(ring) and A scaled to spectral radius 0.9·‖A‖-ish random systems.

Residuals (Frobenius norms, as in rispa's ``relative_residual``)
-----------------------------------------------------------------
CARE: ‖AᵀX + XA − XBR⁻¹BᵀX + Q‖ / (‖Q‖ + 2‖AᵀX‖ + ‖XBR⁻¹BᵀX‖)
DARE: ‖AᵀXA − X − AᵀXB(R + BᵀXB)⁻¹BᵀXA + Q‖
      / (‖Q‖ + ‖AᵀXA‖ + ‖X‖ + ‖AᵀXB(R + BᵀXB)⁻¹BᵀXA‖)

Usage (the environment variables must be set before numpy is imported;
this script sets the thread counts itself)::

    env -u OPENBLAS_CORETYPE -u OPENBLAS_L2_SIZE .venv/bin/python scripts/bench_compare.py

``--quick`` skips the 500-state case.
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
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import scipy  # noqa: E402
import scipy.linalg as sla  # noqa: E402

import control  # noqa: E402
import rispa  # noqa: E402


def blas_info() -> str:
    try:
        from threadpoolctl import threadpool_info
    except ImportError:
        return "threadpoolctl not installed: BLAS kernel unknown"
    rows = []
    for pool in threadpool_info():
        rows.append(
            f"{pool.get('internal_api')} {pool.get('version')} "
            f"(kernel {pool.get('architecture', '?')}, {pool.get('num_threads')} thread(s), "
            f"{Path(pool.get('filepath', '?')).name})"
        )
    return "; ".join(rows) or "no BLAS thread pool found"


def cpu_info() -> str:
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        return platform.processor() or "unknown"
    fields = {}
    for line in out.splitlines():
        key, _, value = line.partition(":")
        fields[key.strip()] = value.strip()
    return f"{fields.get('Model name', '?')}, {fields.get('CPU(s)', '?')} CPU(s)"


def time_call(fn, budget_secs: float, max_repeats: int) -> tuple[float, object]:
    """Median wall time (s) of `fn()` after one warm-up call, and its result."""
    result = fn()
    times = []
    start = time.perf_counter()
    while len(times) < max_repeats:
        t0 = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - t0)
        if len(times) >= 3 and time.perf_counter() - start > budget_secs:
            break
    return statistics.median(times), result


def care_residual(a, b, q, r, x) -> float:
    f = b.T @ x
    quad = f.T @ np.linalg.solve(r, f)
    ax = a.T @ x
    res = ax + ax.T - quad + q
    return float(np.linalg.norm(res) / (np.linalg.norm(q) + 2 * np.linalg.norm(ax) + np.linalg.norm(quad)))


def dare_residual(a, b, q, r, x) -> float:
    f = b.T @ x @ a
    quad = f.T @ np.linalg.solve(r + b.T @ x @ b, f)
    axa = a.T @ x @ a
    res = axa - x - quad + q
    denom = np.linalg.norm(q) + np.linalg.norm(axa) + np.linalg.norm(x) + np.linalg.norm(quad)
    return float(np.linalg.norm(res) / denom)


def ring(states: int):
    r = rispa.Ring(spas=states // 2)
    q, rr = r.weights()
    return np.array(r.A), np.array(r.B), np.array(q), np.array(rr)


def rotated(problem, seed: int):
    a, b, q, r = problem
    rng = np.random.default_rng(seed)
    u, _ = np.linalg.qr(rng.standard_normal(a.shape))
    q2 = u.T @ q @ u
    return u.T @ a @ u, u.T @ b, 0.5 * (q2 + q2.T), r


def criterion_median_ms(bench: str):
    """The median of a criterion bench's last run (``cargo bench --bench riccati``), if any."""
    path = Path(__file__).resolve().parent.parent / "target" / "criterion" / bench / "new" / "estimates.json"
    try:
        import json

        return json.loads(path.read_text())["median"]["point_estimate"] / 1e6
    except (OSError, KeyError, ValueError):
        return None


def target_lines(rows) -> list[str]:
    """The issue's speed and accuracy targets against this run's rows."""
    ratio = {(k, p, n, label): r for k, p, n, label, _, r, _ in rows}
    residual = {(k, p, n, label): res for k, p, n, label, _, _, res in rows}
    slycot = {"CARE": "control.lqr (slycot)", "DARE": "control.dlqr (slycot)"}
    mine = {"CARE": "rispa.care", "DARE": "rispa.dare"}
    out = [
        "## Against the targets",
        "",
        "Dense problems are `ring-rotated` and `random` (rispa finds no structure in them).",
        "",
        "| target | problem | measured | met |",
        "| --- | --- | ---: | --- |",
    ]

    def row(target, problem, value, ok):
        out.append(f"| {target} | {problem} | {value} | {'yes' if ok else 'NO'} |")

    for p in ("ring-rotated", "random"):
        r = ratio.get(("CARE", p, 10, "scipy"))
        if r is not None:
            row("dense CARE, 10 states: ≥ 10× SciPy", p, f"{r:.2f}×", r >= 10)
        r = ratio.get(("CARE", p, 10, slycot["CARE"]))
        if r is not None:
            row("dense CARE, 10 states: ≥ 2× slycot", p, f"{r:.2f}×", r >= 2)
    for n in (100, 500):
        for p in ("ring-rotated", "random"):
            r = ratio.get(("CARE", p, n, slycot["CARE"]))
            if r is not None:
                row(f"dense CARE, {n} states: no slower than slycot", p, f"{r:.2f}×", r >= 1)
            res = residual.get(("CARE", p, n, mine["CARE"]))
            if isinstance(res, float):
                row(f"dense CARE, {n} states: residual ≤ 1e-10", p, f"{res:.1e}", res <= 1e-10)
    worse = []
    for (k, p, n, label), res in residual.items():
        if label != "scipy" or not isinstance(res, float):
            continue
        own = residual.get((k, p, n, mine[k]))
        if not isinstance(own, float) or own > max(res, 1e-15):
            worse.append(f"{k} {p} {n}")
    row(
        "accuracy at least SciPy's (every row above)",
        "all",
        "worse on: " + ", ".join(worse) if worse else "never worse",
        not worse,
    )
    ms = criterion_median_ms("care_structured/circulant_generators/100000")
    if ms is not None:
        row(
            "structured ring of 10⁵ SPAs < 50 ms (criterion, `cargo bench --bench riccati`, last run)",
            "ring",
            f"{ms:.1f} ms",
            ms < 50,
        )
    out.append("")
    return out


def random_problem(n: int, seed: int):
    rng = np.random.default_rng(seed)
    m = max(1, n // 5)
    a = rng.standard_normal((n, n)) / np.sqrt(n)
    b = rng.standard_normal((n, m))
    c = rng.standard_normal((n, n))
    d = rng.standard_normal((m, m))
    return a, b, c.T @ c + 0.1 * np.eye(n), d.T @ d + 0.5 * np.eye(m)


def zoh(problem, dt_secs: float):
    a, b, q, r = problem
    n, m = b.shape
    big = np.zeros((n + m, n + m))
    big[:n, :n] = a * dt_secs
    big[:n, n:] = b * dt_secs
    e = sla.expm(big)
    return e[:n, :n], e[:n, n:], q * dt_secs, r * dt_secs


def care_solvers():
    return {
        "rispa.care": lambda a, b, q, r: rispa.care(a, b, q, r)[0],
        "rispa.lqr": lambda a, b, q, r: rispa.lqr(a, b, q, r)[1],
        "scipy": lambda a, b, q, r: sla.solve_continuous_are(a, b, q, r),
        "scipy balanced=False": lambda a, b, q, r: sla.solve_continuous_are(a, b, q, r, balanced=False),
        "control.lqr (slycot)": lambda a, b, q, r: control.lqr(a, b, q, r, method="slycot")[1],
    }


def dare_solvers():
    return {
        "rispa.dare": lambda a, b, q, r: rispa.dare(a, b, q, r)[0],
        "rispa.dlqr": lambda a, b, q, r: rispa.dlqr(a, b, q, r)[1],
        "scipy": lambda a, b, q, r: sla.solve_discrete_are(a, b, q, r),
        "control.dlqr (slycot)": lambda a, b, q, r: control.dlqr(a, b, q, r, method="slycot")[1],
    }


def run_case(kind, name, n, problem, solvers, residual, reference, rows):
    budget, repeats = (2.0, 200) if n <= 100 else (1.0, 3)
    results = {}
    for label, solve in solvers.items():
        try:
            secs, x = time_call(lambda: solve(*problem), budget, repeats)
            results[label] = (secs, residual(*problem, np.asarray(x)))
        except Exception as exc:  # a failed solve is a result too
            results[label] = (float("nan"), f"{type(exc).__name__}: {exc}")
        print(f"{kind} {name:13s} n={n:4d} {label:24s} {results[label]}", flush=True)
    base = results[reference][0]
    for label, (secs, res) in results.items():
        ratio = secs / base if label != reference and base == base else None
        rows.append((kind, name, n, label, secs, ratio, res))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(Path(__file__).resolve().parent.parent / "BENCHMARKS.md"))
    parser.add_argument("--quick", action="store_true", help="skip the 500-state CARE")
    args = parser.parse_args()

    load_at_start = os.getloadavg()[0]
    rows: list = []
    sizes = [10, 100] if args.quick else [10, 100, 500]
    for n in sizes:
        base = ring(n)
        cases = [("ring", base), ("ring-rotated", rotated(base, n))]
        if n <= 100:
            cases.append(("random", random_problem(n, n)))
        for name, problem in cases:
            run_case("CARE", name, n, problem, care_solvers(), care_residual, "rispa.care", rows)
    for n in [10, 100]:
        ring_d = zoh(ring(n), 1e-3)
        a, b, q, r = random_problem(n, 1000 + n)
        a = 0.9 * a / max(abs(np.linalg.eigvals(a)))
        for name, problem in [("ring", ring_d), ("ring-rotated", rotated(ring_d, n)), ("random", (a, b, q, r))]:
            run_case("DARE", name, n, problem, dare_solvers(), dare_residual, "rispa.dare", rows)

    command = "env -u OPENBLAS_CORETYPE -u OPENBLAS_L2_SIZE .venv/bin/python scripts/bench_compare.py" + (
        " --quick" if args.quick else ""
    )
    lines = [
        "# Riccati benchmarks: rispa against SciPy and python-control",
        "",
        f"Made by `scripts/bench_compare.py` on {datetime.date.today().isoformat()}, all in one run:",
        "",
        "```",
        command,
        "```",
        "",
        f"- machine: {cpu_info()}; {platform.platform()}",
        f"- BLAS (threadpoolctl): {blas_info()}",
        f"- OPENBLAS_CORETYPE={os.environ.get('OPENBLAS_CORETYPE', '(unset)')}, "
        f"OPENBLAS_L2_SIZE={os.environ.get('OPENBLAS_L2_SIZE', '(unset)')}, thread counts forced to 1",
        f"- load average (1 min) at start / end: {load_at_start:.1f} / {os.getloadavg()[0]:.1f} "
        f"on {os.cpu_count()} CPUs (a shared machine: compare the ratios within a run, not times across runs)",
        f"- Python {platform.python_version()}, numpy {np.__version__}, scipy {scipy.__version__}, "
        f"control {control.__version__}, slycot {__import__('slycot').__version__}, "
        f"rispa {getattr(rispa, '__version__', '?')}",
        "",
        "Times are medians of repeated calls from Python (one warm-up call first; at 500",
        "states three calls). *× rispa* is the solver's time over rispa's (`rispa.care` /",
        "`rispa.dare`) on the same problem in this run: above 1 means rispa is faster.",
        "Residuals use one formula for every solver (see the script's docstring).",
        "`ring` lets rispa use the decoupled structure; `ring-rotated` and `random` are",
        "dense for every solver.",
        "",
        "| equation | problem | states | solver | median time | × rispa | relative residual |",
        "| --- | --- | ---: | --- | ---: | ---: | ---: |",
    ]
    for kind, name, n, label, secs, ratio, res in rows:
        if secs != secs:
            t = "failed"
        elif secs >= 1:
            t = f"{secs:.2f} s"
        else:
            t = f"{secs * 1e3:.3g} ms"
        rr = "" if ratio is None else f"{ratio:.2f}"
        rs = f"{res:.1e}" if isinstance(res, float) else str(res).replace("|", "/")[:80]
        lines.append(f"| {kind} | {name} | {n} | {label} | {t} | {rr} | {rs} |")
    lines.append("")
    lines.extend(target_lines(rows))
    Path(args.out).write_text("\n".join(lines), encoding="utf-8")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

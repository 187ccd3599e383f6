"""Figures of rispa trajectories, recordings and calibrations, with matplotlib.

An optional extra: ``pip install "rispa[plot]"`` brings matplotlib. Each
function returns the :class:`matplotlib.figure.Figure` it drew on (pass
``ax=`` to draw into an existing Axes where a function takes one), so it
works in notebooks, scripts and without a display (the Agg backend).

The same figures, drawn in Rust for files and reports, come from
``rispa plot`` and ``rispa report``.

Units: time in s, occlusion in percent (the radial ratio q/R0 times 100),
pressure in kPa, sensor readings in counts, lengths in mm.

Examples
--------
>>> import rispa, rispa.plot
>>> fig = rispa.plot.trajectory(rispa.generate_symmetric(0.6))   # doctest: +SKIP
>>> fig.savefig("sym60.png", dpi=200)                           # doctest: +SKIP
"""

from __future__ import annotations

import json
import math
import os
from typing import Any, Mapping, Optional, Sequence, Union, cast

import numpy as np

__all__ = ["trajectory", "recording", "calibration", "shape", "design", "PERCENT"]

#: Percent per occlusion ratio.
PERCENT = 100.0

# Okabe and Ito's colour-blind-safe colours, as the Rust figures use them.
_COLOURS = ["#0072b2", "#d55e00", "#009e73", "#cc79a7", "#e69f00", "#56b4e9", "#785a28"]


def _pyplot() -> Any:
    """``matplotlib.pyplot``, or one ImportError that names the extra to install."""
    try:
        import matplotlib.pyplot as plt
    except ImportError:
        raise ImportError('rispa.plot needs matplotlib: pip install "rispa[plot]"') from None
    return plt


def _colour(i: int) -> str:
    return _COLOURS[i % len(_COLOURS)]


def _invalid(message: str) -> Exception:
    from . import InvalidInputError

    return InvalidInputError(message)


def _read(obj: Any, what: str = "trajectory") -> Any:
    """A path becomes ``rispa.read(path)``; a Trajectory or Recording is returned as it is."""
    if isinstance(obj, (str, os.PathLike)):
        from . import read

        return read(obj)
    from . import Recording, Trajectory

    if isinstance(obj, (Trajectory, Recording)):
        return obj
    raise _invalid(
        f"{what}: {type(obj).__name__} is not a trajectory or recording; give a path, "
        "a rispa.Trajectory or a rispa.Recording"
    )


def _arrays(obj: Any) -> dict[str, Any]:
    """Time, occlusion, reference, pressure and clamps of a Trajectory or a Recording (first repeat)."""
    obj = _read(obj)
    from . import Trajectory

    if isinstance(obj, Trajectory):
        return {
            "time_secs": np.asarray(obj.time_secs),
            "occlusion": np.asarray(obj.occlusion),
            "reference": np.asarray(obj.reference_occlusion),
            "reference_time_secs": np.asarray(obj.time_secs),
            "pressure_time_secs": np.asarray(obj.time_secs),
            "pressure_kpa": np.asarray(obj.pressure_kpa),
            "clamped": np.asarray(obj.clamped),
            "measured_on": "simulated",
        }
    state = obj.state
    if len(state.get("time_secs", [])) and "repeat" not in state:
        reference, command = obj.reference, obj.command
        return {
            "time_secs": np.asarray(state["time_secs"]),
            "occlusion": np.asarray(state["occlusion"]),
            "reference": np.asarray(reference["occlusion"]),
            "reference_time_secs": np.asarray(reference["time_secs"]),
            "pressure_time_secs": np.asarray(command["time_secs"]),
            "pressure_kpa": np.asarray(command["pressure_kpa"]),
            "clamped": np.asarray(state["clamped"]),
            "measured_on": "simulated",
        }
    runs = _repeats(obj)
    first = runs["runs"][0] if runs["runs"] else None
    if first is None:
        raise _invalid(f"{obj.path}: no /rispa/state or /rispa/sensors messages to plot")
    return {
        "time_secs": first["time_secs"],
        "occlusion": first["occlusion"],
        "reference": first["reference"],
        "reference_time_secs": first["reference_time_secs"],
        "pressure_time_secs": first["pressure_time_secs"],
        "pressure_kpa": first["pressure_kpa"],
        "clamped": None,
        "measured_on": "measured, repeat 0",
    }


def _repeats(rec: Any) -> dict[str, Any]:
    """Per repeat of a rig recording, its samples from its first reference on (times from there)."""
    sensors, reference, command, truth = rec.sensors, rec.reference, rec.command, rec.truth
    if not len(sensors.get("time_secs", [])) or not len(reference.get("time_secs", [])):
        raise _invalid(f"{rec.path}: not a rig recording (no /rispa/sensors and /rispa/reference)")
    repeats = np.unique(reference.get("repeat", np.zeros(len(reference["time_secs"]), dtype=int)))

    def select(topic: Mapping[str, Any], r: int, start: float) -> np.ndarray:
        rep = topic.get("repeat", np.zeros(len(topic["time_secs"]), dtype=int))
        mask: np.ndarray = (rep == r) & (topic["time_secs"] >= start - 1e-9)
        return mask

    runs = []
    for r in repeats:
        rows = reference.get("repeat", np.zeros(len(reference["time_secs"]), dtype=int)) == r
        start = float(reference["time_secs"][rows][0])
        s = select(sensors, r, start)
        occlusion = np.array(sensors["occlusion"][s], dtype=float)
        valid = sensors.get("valid")
        if valid is not None:
            occlusion[~np.asarray(valid[s], dtype=bool)] = np.nan
        c = select(command, r, start)
        run = {
            "time_secs": sensors["time_secs"][s] - start,
            "occlusion": occlusion,
            "reference": reference["occlusion"][rows],
            "reference_time_secs": reference["time_secs"][rows] - start,
            "pressure_time_secs": command["time_secs"][c] - start,
            "pressure_kpa": command["pressure_kpa"][c],
            "truth": None,
        }
        if len(truth.get("time_secs", [])):
            t = select(truth, r, start)
            run["truth"] = truth["occlusion"][t]
        runs.append(run)
    return {"runs": runs}


def _stack(runs: Sequence[np.ndarray]) -> np.ndarray:
    """Repeats × ticks × SPAs, NaN where a repeat is shorter."""
    ticks = max(len(r) for r in runs)
    n = runs[0].shape[1]
    out = np.full((len(runs), ticks, n), np.nan)
    for k, r in enumerate(runs):
        out[k, : len(r)] = r
    return out


def _finish(fig: Any, title: str) -> Any:
    fig.suptitle(title, fontsize=11)
    return fig


def _name(obj: Any) -> str:
    path = getattr(obj, "path", None)
    return os.path.basename(str(path)) if path is not None else type(obj).__name__


def _metadata(obj: Any) -> Mapping[str, str]:
    """The ``rispa`` metadata record (a Recording nests it by record name, a Trajectory does not)."""
    meta = getattr(obj, "metadata", None) or {}
    inner = meta.get("rispa")
    return inner if isinstance(inner, Mapping) else meta


def _title(obj: Any) -> str:
    """The file's name and its scenario, e.g. ``open-0.6.mcap: symmetric 60 %, open loop``."""
    meta = _metadata(obj)
    parts = []
    try:
        scenario = json.loads(meta.get("scenario") or meta.get("source_scenario") or "null")
    except (TypeError, ValueError):
        scenario = None
    if isinstance(scenario, Mapping) and "kind" in scenario:
        occlusion = scenario.get("occlusion")
        parts.append(
            f"{scenario['kind']} {occlusion * PERCENT:g} %"
            if isinstance(occlusion, (int, float))
            else str(scenario["kind"])
        )
    try:
        control = json.loads(meta.get("control") or "null")
    except (TypeError, ValueError):
        control = None
    if isinstance(control, Mapping) and "kind" in control:
        parts.append(str(control["kind"]).replace("_", " "))
    name = _name(obj) if getattr(obj, "path", None) is not None else "generated trajectory"
    return f"{name}: {', '.join(parts)}" if parts else name


def trajectory(obj: Any, *, title: Optional[str] = None) -> Any:
    """Occlusion and pressure per SPA over time, the reference dashed, clamps marked.

    Parameters
    ----------
    obj : Trajectory, Recording or path
        A generated trajectory, or a rig recording (its first repeat, measured).
    title : str, optional
        The figure's title; default: the file name.

    Returns
    -------
    matplotlib.figure.Figure
        Two Axes: occlusion (%) and pressure (kPa) against time (s).
    """
    plt = _pyplot()
    obj = _read(obj)
    a = _arrays(obj)
    fig, (top, bottom) = plt.subplots(2, 1, sharex=True, figsize=(4.8, 5.2), constrained_layout=True)
    n = a["occlusion"].shape[1]
    for i in range(n):
        top.plot(a["time_secs"], a["occlusion"][:, i] * PERCENT, color=_colour(i), label=f"SPA {i}")
        top.plot(a["reference_time_secs"], a["reference"][:, i] * PERCENT, color=_colour(i), ls="--", lw=1)
        bottom.plot(a["pressure_time_secs"], a["pressure_kpa"][:, i], color=_colour(i))
    top.plot([], [], color="k", ls="--", lw=1, label="reference")
    if a["clamped"] is not None and np.any(a["clamped"]):
        samples, spas = np.nonzero(a["clamped"])
        bottom.plot(a["pressure_time_secs"][samples], a["pressure_kpa"][samples, spas], "x", color="#c81e1e", label="clamped")
        bottom.legend(fontsize=8)
    top.set_ylabel("occlusion (%)")
    top.set_title(f"occlusion ({a['measured_on']})", fontsize=9)
    bottom.set_ylabel("pressure (kPa)")
    bottom.set_xlabel("time (s)")
    top.legend(fontsize=8, ncol=2)
    return _finish(fig, title or _title(obj))


def recording(obj: Any, simulation: Any = None, *, title: Optional[str] = None) -> Any:
    """Per SPA: the median over repeats with a ±1 standard deviation band, the truth, the reference, the simulation.

    Parameters
    ----------
    obj : Recording or path
        A rig recording (``rispa.replay``).
    simulation : Trajectory, Recording or path, optional
        The trajectory that was replayed, drawn dash-dot.
    title : str, optional
        The figure's title; default: the file name.

    Returns
    -------
    matplotlib.figure.Figure
        One Axes per SPA: occlusion (%) against time (s).
    """
    plt = _pyplot()
    obj = _read(obj, "recording")
    runs = _repeats(obj)["runs"]
    measured = _stack([r["occlusion"] for r in runs]) * PERCENT
    times = runs[0]["time_secs"][: measured.shape[1]]
    median = np.nanmedian(measured, axis=0)
    std = np.nanstd(measured, axis=0, ddof=1) if len(runs) > 1 else np.zeros_like(median)
    truth = None
    if runs[0]["truth"] is not None:
        truth = np.nanmedian(_stack([r["truth"] for r in runs]) * PERCENT, axis=0)
    sim = _arrays(_read(simulation, "simulation")) if simulation is not None else None
    n = median.shape[1]
    cols = min(n, 3)
    rows = math.ceil(n / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3.2 * cols, 2.6 * rows), squeeze=False, constrained_layout=True)
    for i in range(rows * cols):
        ax = axes[i // cols][i % cols]
        if i >= n:
            ax.axis("off")
            continue
        t = times[: len(median)]
        ax.fill_between(t, median[: len(t), i] - std[: len(t), i], median[: len(t), i] + std[: len(t), i],
                        color=_colour(0), alpha=0.25, lw=0, label="± std")
        ax.plot(t, median[: len(t), i], color=_colour(0), label=f"median of {len(runs)}")
        if truth is not None:
            ax.plot(t, truth[: len(t), i], color="#00783c", ls=":", label="truth")
        ax.plot(runs[0]["reference_time_secs"], runs[0]["reference"][:, i] * PERCENT, color="#c81e1e", ls="--",
                lw=1, label="reference")
        if sim is not None:
            ax.plot(sim["time_secs"], sim["occlusion"][:, i] * PERCENT, color="k", ls="-.", lw=1, label="simulation")
        ax.set_title(f"SPA {i}", fontsize=9)
        ax.set_xlabel("time (s)")
        ax.set_ylabel("occlusion (%)")
    axes[0][0].legend(fontsize=7)
    return _finish(fig, title or _title(obj))


_CALIBRATION_KEYS = ("points", "staircase", "spas", "sensors", "lumen_radius_mm")


def _load_calibration(cal: Any) -> Mapping[str, Any]:
    """The calibration's JSON form from a path, a dict or ``rispa.calibrate()``'s result."""
    name = "calibration"
    if isinstance(cal, (str, os.PathLike)):
        from . import InvalidFileError, MissingFileError

        name = os.fspath(cal)
        try:
            with open(cal, encoding="utf-8") as f:
                data = json.load(f)
        except FileNotFoundError:
            raise MissingFileError(f"{name}: no such file") from None
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
            raise InvalidFileError(f"{name}: not a calibration JSON file ({error})") from None
    elif isinstance(cal, Mapping):
        data = cal
    elif callable(getattr(cal, "to_dict", None)):
        data = cal.to_dict()
    else:
        raise _invalid(
            f"calibration: {type(cal).__name__} is not a calibration; "
            "give a path, a dict or rispa.calibrate()'s result"
        )
    missing = [k for k in _CALIBRATION_KEYS if k not in data] if isinstance(data, Mapping) else list(_CALIBRATION_KEYS)
    if missing:
        raise _invalid(f"{name}: not a calibration (no {', '.join(missing)})")
    if not data["points"]:
        raise _invalid(f"{name}: the calibration has no staircase points to plot")
    checked: Mapping[str, Any] = data
    return checked


#: Below this pressure the bellows fold (the paper's nonlinear region), as rispa analyze marks it.
_NONLINEAR_BELOW_KPA = -10.0


def _sensor_occlusion(model: Mapping[str, Any], counts: np.ndarray, lumen_radius_mm: float) -> np.ndarray:
    """The fitted counts → occlusion law of one sensor (see rispa_hw::calibration::SensorModel)."""
    if model["kind"] == "inverse_square":
        over = np.maximum(counts - model["offset_counts"], 0.5)
        fitted: np.ndarray = (np.sqrt(model["gain_counts_mm2"] / over) - model["distance_mm"]) / lumen_radius_mm
        return fitted
    tabled: np.ndarray = np.interp(counts, model["counts"], model["occlusion"])
    return tabled


def calibration(cal: Any, *, title: Optional[str] = None) -> Any:
    """The staircase samples, pressure → occlusion per SPA with the mean ± std of all SPAs and the fits, counts → occlusion per sensor.

    Parameters
    ----------
    cal : path, dict or rispa.calibrate()'s result
        A calibration (the JSON ``rispa calibrate`` writes).
    title : str, optional
        The figure's title.

    Returns
    -------
    matplotlib.figure.Figure
        Three Axes: occlusion (%) over time (s) at the samples, against pressure (kPa), against counts.
    """
    plt = _pyplot()
    c = _load_calibration(cal)
    points = c["points"]
    stair = c["staircase"]
    pressure = np.array([p["pressure_kpa"] for p in points], dtype=float)
    reference = np.array([p["reference_occlusion"] for p in points], dtype=float) * PERCENT
    times = np.arange(len(points)) * stair["step_secs"] + stair["sample_at_secs"]
    fig, (a, b, d) = plt.subplots(1, 3, figsize=(10.5, 3.4), constrained_layout=True)
    n = reference.shape[1]
    for i in range(n):
        a.plot(times, reference[:, i], "o-", ms=2.5, lw=0.8, color=_colour(i), label=f"SPA {i}")
        b.plot(pressure, reference[:, i], "o", ms=2.5, mfc="none", color=_colour(i))
        spa = c["spas"][i]
        b.plot(spa["pressure_kpa"], np.asarray(spa["occlusion"]) * PERCENT, color=_colour(i), lw=0.9)
    mean, std = reference.mean(axis=1), reference.std(axis=1, ddof=1) if n > 1 else np.zeros(len(points))
    b.fill_between(pressure, mean - std, mean + std, color="0.5", alpha=0.3, lw=0, label="± std of all SPAs")
    b.plot(pressure, mean, color="k", lw=1.6, label="mean of all SPAs")
    b.axvspan(stair["pressure_min_kpa"], _NONLINEAR_BELOW_KPA, color="#f3dcb4", alpha=0.6, lw=0, zorder=0,
              label=f"nonlinear region (< {_NONLINEAR_BELOW_KPA:g} kPa)")
    for i, sensor in enumerate(c["sensors"]):
        counts = np.array([p["counts"][i] if p["counts"][i] is not None else np.nan for p in points], dtype=float)
        d.plot(counts, reference[:, i], "o", ms=2.5, mfc="none", color=_colour(i))
        ok = np.isfinite(counts)
        if ok.sum() > 1:
            grid = np.linspace(counts[ok].min(), counts[ok].max(), 120)
            d.plot(grid, _sensor_occlusion(sensor["model"], grid, c["lumen_radius_mm"]) * PERCENT, color=_colour(i), lw=0.9)
    a.set(xlabel="time (s)", ylabel="occlusion (%)", title="staircase samples")
    b.set(xlabel="applied pressure (kPa)", ylabel="occlusion (%)", title="pressure → occlusion")
    d.set(xlabel="sensor reading (counts)", ylabel="occlusion (%)", title="counts → occlusion")
    a.legend(fontsize=7)
    b.legend(fontsize=7)
    rig = c.get("rig", {})
    return _finish(fig, title or f"calibration of the {rig.get('kind', '?')} rig {rig.get('instance', '')}".strip())


def shape(obj: Any, times_secs: Optional[Sequence[float]] = None, ax: Any = None) -> Any:
    """The ring's tips and lumen polygon at chosen times, the reference dashed red (the paper's Fig. 6).

    Parameters
    ----------
    obj : Trajectory, Recording or path
        A trajectory, or a rig recording (its first repeat, measured).
    times_secs : sequence of float, optional
        Times (s) to draw; default: 0, 10, 25, 50 and 100 % of the run.
    ax : matplotlib.axes.Axes, optional
        Where to draw; default: a new figure.

    Returns
    -------
    matplotlib.figure.Figure
    """
    plt = _pyplot()
    obj = _read(obj)
    a = _arrays(obj)
    if obj.lumen_radius_mm is None or obj.spa_angles_rad is None:
        raise _invalid(f"{_name(obj)}: no ring geometry (lumen radius, SPA angles) in the file's metadata")
    r0 = float(obj.lumen_radius_mm)
    angles = np.asarray(obj.spa_angles_rad)
    if ax is None:
        fig, ax = plt.subplots(figsize=(4.6, 4.6), constrained_layout=True)
    else:
        fig = ax.figure
    t = a["time_secs"]
    end = float(t[-1]) if len(t) else 0.0
    times = list(times_secs) if times_secs is not None else sorted({0.0, 0.1 * end, 0.25 * end, 0.5 * end, end})
    circle = np.linspace(0, 2 * np.pi, 121)
    ax.plot((r0 + 1) * np.cos(circle), (r0 + 1) * np.sin(circle), color="0.45", lw=2, label="frame")
    ax.plot(r0 * np.cos(circle), r0 * np.sin(circle), color="#5a96e6", ls="--", lw=1, label="relaxed lumen")
    blues = plt.get_cmap("Blues")
    for j, when in enumerate(times):
        k = int(np.argmin(np.abs(t - when)))
        radius = r0 * (1 - a["occlusion"][k])
        x, y = radius * np.cos(angles), radius * np.sin(angles)
        colour = blues(0.35 + 0.6 * j / max(len(times) - 1, 1))
        ax.plot(np.append(x, x[0]), np.append(y, y[0]), "o-", ms=3, color=colour, label=f"t = {t[k]:.3g} s")
    k = int(np.argmin(np.abs(a["reference_time_secs"] - times[-1])))
    radius = r0 * (1 - a["reference"][k])
    x, y = radius * np.cos(angles), radius * np.sin(angles)
    ax.plot(np.append(x, x[0]), np.append(y, y[0]), color="#c81e1e", ls="--", label="reference")
    ax.set_aspect("equal")
    ax.set(xlabel="x (mm)", ylabel="y (mm)")
    ax.legend(fontsize=7, loc="upper right")
    return _finish(fig, _title(obj))


def design(tip_width_mm: Union[None, float, Sequence[float]] = None, ring: Any = None, ax: Any = None) -> Any:
    """The most SPAs of a tip width that fit against symmetric occlusion (``Ring.max_spas_that_fit``).

    Parameters
    ----------
    tip_width_mm : float or sequence of float, optional
        Effective tip widths (mm); default: the ring's.
    ring : Ring, optional
        The ring (its relaxed lumen radius); default: ``rispa.Ring()``, the paper's.
    ax : matplotlib.axes.Axes, optional
        Where to draw.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from . import Ring

    plt = _pyplot()
    ring = ring if ring is not None else Ring()
    if tip_width_mm is None:
        widths = [ring.tip_width_mm]
    elif np.isscalar(tip_width_mm):
        widths = [tip_width_mm]
    else:
        widths = list(cast("Sequence[float]", tip_width_mm))
    if ax is None:
        fig, ax = plt.subplots(figsize=(4.8, 3.6), constrained_layout=True)
    else:
        fig = ax.figure
    occlusion = np.linspace(0.0, 1.0, 401)
    for j, w in enumerate(widths):
        fits = [ring.max_spas_that_fit(float(e), tip_width_mm=float(w)) for e in occlusion]
        ax.step(occlusion * PERCENT, fits, where="post", color=_colour(j), label=f"tip width {w:g} mm")
    ax.plot([80.0], [5], "o", color="#c81e1e", label="the paper: 5 at 80 %")
    ax.set(xlabel="symmetric occlusion (%)", ylabel="SPAs that fit (count)")
    ax.set_title(f"SPAs that fit in a {2 * ring.lumen_radius_mm:g} mm lumen", fontsize=10)
    ax.legend(fontsize=8)
    return fig

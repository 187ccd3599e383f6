"""Notebook display and ``.plot()`` for rispa's results: the analysis table, the calibration, trajectories and recordings.

:class:`rispa.AnalysisResult` and :class:`rispa.CalibrationResult` take their
``_repr_html_`` (Jupyter shows the paper's table, or the calibration's fits)
and ``.plot()`` (:mod:`rispa.plot`, matplotlib) from here; the functions take
a result object or its JSON form (``to_dict()``). ``Trajectory.plot()`` and
``Recording.plot()`` are attached to the native classes here.
"""

from __future__ import annotations

import html
import os
from typing import Any, Mapping, Optional

__all__ = ["analysis_html", "attach_plot_methods", "calibration_html", "plot_analysis", "plot_calibration"]

_PERCENT = 100.0


def _pct(ratio: Optional[float], signed: bool = False) -> str:
    if ratio is None:
        return "–"
    return f"{ratio * _PERCENT:+.2f} %" if signed else f"{ratio * _PERCENT:.2f} %"


def _table(head: list[str], rows: list[list[str]], caption: str) -> str:
    cells = "".join(f"<th>{html.escape(h)}</th>" for h in head)
    body = "".join(
        "<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in row) + "</tr>" for row in rows
    )
    return (
        f"<table><caption>{html.escape(caption)}</caption>"
        f"<thead><tr>{cells}</tr></thead><tbody>{body}</tbody></table>"
    )


def _get(obj: Any, name: str, default: Any = None) -> Any:
    """A field of a result, whether it is a dict (the JSON form) or a result object."""
    if isinstance(obj, Mapping):
        return obj.get(name, default)
    return getattr(obj, name, default)


def analysis_html(result: Any) -> str:
    """``rispa.analyze``'s result as the paper's table (Table 2): one row per SPA."""
    rows = []
    for row in _get(result, "rows", ()) or ():
        m = _get(row, "measured")
        if _get(row, "moving"):
            timing = "tracking std " + _pct(_get(m, "tracking_error_std"))
        elif _get(m, "settling_time_secs") is not None:
            timing = f"{_get(m, 'settling_time_secs'):.2f} s ({_get(m, 'settled_repeats')}/{_get(result, 'repeats')})"
        else:
            timing = "not settled"
        truth = _get(row, "truth")
        rows.append([
            str(_get(row, "spa")),
            _pct(_get(row, "target")),
            f"{_pct(_get(m, 'final_median'))} ± {_pct(_get(m, 'final_std'))}",
            _pct(_get(m, "error"), signed=True),
            timing,
            _pct(_get(truth, "error"), signed=True) if truth else "–",
            f"{_get(row, 'hold_pressure_kpa'):.1f}",
            "nonlinear" if _get(row, "nonlinear") else "linear",
        ])
    caption = (
        f"{os.path.basename(str(_get(result, 'file', '')))}: {_get(result, 'repeats')} repeats, "
        f"measured on {_get(result, 'measurement')}; median |error| {_pct(_get(result, 'median_abs_error'))}"
    )
    return _table(
        ["SPA", "target", "final (median ± std)", "error", "settling / tracking", "truth error", "hold kPa", "region"],
        rows,
        caption,
    )


def calibration_html(result: Any) -> str:
    """``rispa.calibrate``'s result as a table of its fits: one row per SPA and its sensor."""
    rows = []
    for i, (spa, sensor) in enumerate(zip(_get(result, "spas", ()) or (), _get(result, "sensors", ()) or ())):
        low, high = _get(spa, "occlusion_range")
        rows.append([
            str(i),
            f"{_pct(low)} … {_pct(high)}",
            _pct(_get(spa, "interpolation_rms")),
            str(_get(sensor, "model")["kind"]).replace("_", " "),
            _pct(_get(sensor, "rms_residual")),
        ])
    rig = _get(result, "rig") or {}
    return _table(
        ["SPA", "occlusion over the valve range", "map interpolation RMS", "sensor law", "sensor RMS"],
        rows,
        f"calibration of the {_get(rig, 'kind', '?')} rig {_get(rig, 'instance', '')}".strip(),
    )


def plot_analysis(result: Any, simulation: Any = None, **kwargs: Any) -> Any:
    """The analysed recording's figure (:func:`rispa.plot.recording`)."""
    from . import plot

    return plot.recording(_get(result, "file"), simulation=simulation, **kwargs)


def plot_calibration(result: Any, **kwargs: Any) -> Any:
    """The calibration figure (:func:`rispa.plot.calibration`)."""
    from . import plot

    return plot.calibration(result, **kwargs)


def _trajectory_plot(self: Any, **kwargs: Any) -> Any:
    """This trajectory's figure (:func:`rispa.plot.trajectory`): occlusion and pressure per SPA."""
    from . import plot

    return plot.trajectory(self, **kwargs)


def _recording_plot(self: Any, **kwargs: Any) -> Any:
    """This file's figure: :func:`rispa.plot.recording` for a rig recording, else :func:`rispa.plot.trajectory`."""
    from . import plot

    if len(self.sensors.get("time_secs", [])):
        return plot.recording(self, **kwargs)
    return plot.trajectory(self, **kwargs)


def attach_plot_methods(trajectory_type: Any, recording_type: Any) -> None:
    """Gives the native ``Trajectory`` and ``Recording`` a ``.plot()``."""
    trajectory_type.plot = _trajectory_plot
    recording_type.plot = _recording_plot

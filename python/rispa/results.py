"""What :func:`rispa.replay`, :func:`rispa.calibrate`, :func:`rispa.analyze` and :func:`rispa.identify` return.

Each result is a frozen dataclass with one attribute per field of the
library's report (units in the names, occlusion as a 0..1 ratio) and a
``to_dict()`` that gives the JSON form the CLI's ``--json`` prints. Nested
parts are result objects too; lists are tuples.
"""

from __future__ import annotations

import dataclasses
import typing
from dataclasses import dataclass
from typing import Any, Mapping, Optional, Tuple


class _Result:
    """Shared construction from, and conversion to, the JSON form."""

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Any:
        """Builds the result from its JSON form (as ``to_dict()`` gives it).

        Raises
        ------
        TypeError
            For a key the class does not have, or one it needs that is missing.
        """
        fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
        unknown = sorted(set(data) - set(fields))
        if unknown:
            raise TypeError(f"{cls.__name__}: unknown fields {unknown}")
        hints = typing.get_type_hints(cls)
        return cls(**{name: _convert(hints[name], value) for name, value in data.items()})

    def to_dict(self) -> dict[str, Any]:
        """The JSON form: plain dicts, lists, numbers and strings."""
        plain: dict[str, Any] = _plain(self)
        return plain


def _convert(hint: Any, value: Any) -> Any:
    """`value` (JSON) as the type `hint` names: result classes, tuples, optionals."""
    origin = typing.get_origin(hint)
    args = typing.get_args(hint)
    if value is None:
        return None
    if origin is typing.Union:
        inner = [a for a in args if a is not type(None)]
        return _convert(inner[0], value) if len(inner) == 1 else value
    if origin in (tuple, Tuple):
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_convert(args[0], v) for v in value)
        return tuple(_convert(a, v) for a, v in zip(args, value))
    if isinstance(hint, type) and issubclass(hint, _Result):
        return hint.from_dict(value)
    return value


def _plain(value: Any) -> Any:
    if isinstance(value, _Result):
        return {f.name: _plain(getattr(value, f.name)) for f in dataclasses.fields(value)}  # type: ignore[arg-type]
    if isinstance(value, tuple):
        return [_plain(v) for v in value]
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    return value


@dataclass(frozen=True)
class JitterStats(_Result):
    """Timing of a real-time loop: how late the ticks started."""

    ticks: int
    mean_secs: float
    p99_secs: float
    max_secs: float
    overruns: int


@dataclass(frozen=True)
class FaultRecord(_Result):
    """A fault the replay detected: a sensor dropout, a valve, the rig's hardware."""

    time_secs: float
    repeat: int
    channel: int
    message: str


@dataclass(frozen=True)
class VentCheck(_Result):
    """The check after a run's vent: the valve feedback read until every channel was down.

    A vent that does not bring every channel down raises :class:`RispaError`
    (``vent FAILED: SPA 2 at 87.5 kPa …``) instead of returning a result.
    """

    vented: bool
    not_vented: Tuple[int, ...]
    last_pressure_pa: Tuple[float, ...]
    check_secs: float
    vent_error: Optional[str]
    read_error: Optional[str]


@dataclass(frozen=True)
class ReplayResult(_Result):
    """What :func:`rispa.replay` did.

    Attributes
    ----------
    status : str
        ``"completed"``, ``"interrupted"`` or ``"faulted"``.
    signal : int or None
        The signal that stopped it (``"interrupted"``).
    fault : FaultRecord or None
        The fault that stopped it (``"faulted"``).
    path : str
        The recording.
    repeats_completed : int
    ticks : int
        Trajectory ticks recorded, all repeats.
    plan_ticks : int
        Ticks per pass through the trajectory.
    rate_hz : float
        The trajectory's rate (Hz).
    jitter : JitterStats
        Loop timing (real time only; zeros at ``speed="max"``).
    faults : tuple of FaultRecord
        Every fault or dropout logged.
    clamped_ticks : int
        Ticks with at least one clamped command (closed loop).
    median_abs_error : float or None
        Median over SPAs of the final error of a completed run (its analysis).
    vent : VentCheck
        The check after the vent (every channel down, and how long it took).
    """

    status: str
    signal: Optional[int]
    fault: Optional[FaultRecord]
    path: str
    repeats_completed: int
    ticks: int
    plan_ticks: int
    rate_hz: float
    jitter: JitterStats
    faults: Tuple[FaultRecord, ...]
    clamped_ticks: int
    median_abs_error: Optional[float]
    vent: VentCheck


@dataclass(frozen=True)
class RigIdentity(_Result):
    """Which rig a calibration belongs to."""

    kind: str
    name: str
    n_channels: int
    instance: str


@dataclass(frozen=True)
class StaircaseSettings(_Result):
    """The calibration staircase (kPa, s, Hz)."""

    pressure_min_kpa: float
    pressure_max_kpa: float
    step_kpa: float
    step_secs: float
    sample_at_secs: float
    rate_hz: float
    direction: str = "up"
    recording: Optional[str] = None


@dataclass(frozen=True)
class SpaCalibration(_Result):
    """One SPA's pressure → occlusion map (monotone, piecewise linear)."""

    pressure_kpa: Tuple[float, ...]
    occlusion: Tuple[float, ...]
    rms_residual: float
    interpolation_rms: float
    occlusion_range: Tuple[float, float]
    hysteresis_occlusion: Optional[float] = None


@dataclass(frozen=True)
class SensorCalibration(_Result):
    """One sensor's counts → occlusion law and how well it fits.

    ``model`` is ``{"inverse_square": {"gain_counts_mm2", "offset_counts",
    "distance_mm"}}`` or ``{"piecewise": {"counts", "occlusion"}}``.
    """

    model: Mapping[str, Any]
    rms_residual: float
    max_residual: float
    points: int


@dataclass(frozen=True)
class StaircasePoint(_Result):
    """One staircase sample: set-point (kPa), feedback (kPa), counts, reference occlusion."""

    pressure_kpa: float
    feedback_kpa: Tuple[float, ...]
    counts: Tuple[Optional[int], ...]
    reference_occlusion: Tuple[float, ...]
    falling: bool = False


@dataclass(frozen=True)
class CalibrationResult(_Result):
    """A calibration (what ``cal.json`` holds) and where :func:`rispa.calibrate` wrote it."""

    format: str
    format_version: int
    tool_version: str
    rig: RigIdentity
    reference_source: str
    lumen_radius_mm: float
    staircase: StaircaseSettings
    spas: Tuple[SpaCalibration, ...]
    sensors: Tuple[SensorCalibration, ...]
    points: Tuple[StaircasePoint, ...]
    path: Optional[str] = None
    staircase_path: Optional[str] = None

    def _repr_html_(self) -> str:
        """A table of the fits per SPA and sensor, for notebooks."""
        from ._display import calibration_html

        return calibration_html(self)

    def plot(self, **kwargs: Any) -> Any:
        """The calibration figure (:func:`rispa.plot.calibration`; needs ``rispa[plot]``)."""
        from ._display import plot_calibration

        return plot_calibration(self, **kwargs)


@dataclass(frozen=True)
class AnalysisOptions(_Result):
    """What the analysis counts as final, settled and nonlinear."""

    final_window_secs: float
    settling_band: float
    nonlinear_occlusion: float
    nonlinear_pressure_kpa: float


@dataclass(frozen=True)
class SignalStats(_Result):
    """One signal's statistics for one SPA over the repeats (occlusion ratios)."""

    final_occlusion: Tuple[float, ...]
    final_median: float
    final_std: float
    error: float
    settling_time_secs: Optional[float]
    settled_repeats: int
    settling_to_target_secs: Optional[float]
    settled_to_target_repeats: int
    tracking_bias: Optional[float]
    tracking_error_std: Optional[float]
    tracking_error_rms: float
    repeat_spread: Optional[float]


@dataclass(frozen=True)
class SpaRow(_Result):
    """One row of the paper's table: an SPA, its target, and its statistics."""

    spa: int
    target: float
    moving: bool
    hold_pressure_kpa: float
    nonlinear: bool
    measured: SignalStats
    truth: Optional[SignalStats]


@dataclass(frozen=True)
class AnalysisResult(_Result):
    """The paper's table of a recording (what ``rispa analyze --json`` prints)."""

    file: str
    n_spas: int
    repeats: int
    complete_repeats: int
    incomplete_repeats: int
    measurement: str
    occlusion_metric: str
    options: AnalysisOptions
    rows: Tuple[SpaRow, ...]
    dropped_out_spas: Tuple[int, ...]
    summary_spas: int
    median_abs_error: float
    max_abs_error: float
    truth_median_abs_error: Optional[float]
    median_repeat_spread: Optional[float]
    median_tracking_std: Optional[float]
    median_tracking_bias: Optional[float]
    nonlinear: bool
    control: Optional[str]

    def _repr_html_(self) -> str:
        """The paper's table (Table 2 style), for notebooks."""
        from ._display import analysis_html

        return analysis_html(self)

    def plot(self, simulation: Any = None, **kwargs: Any) -> Any:
        """The analysed recording's figure (:func:`rispa.plot.recording`; needs ``rispa[plot]``)."""
        from ._display import plot_analysis

        return plot_analysis(self, simulation=simulation, **kwargs)


@dataclass(frozen=True)
class Estimate(_Result):
    """An identified value and its standard error."""

    value: float
    std_error: float


@dataclass(frozen=True)
class FixedParameter(_Result):
    """A parameter the data do not determine, the value kept, and why."""

    name: str
    value: float
    reason: str


@dataclass(frozen=True)
class MapPoints(_Result):
    """A pressure → occlusion map through its points (kPa, ratio)."""

    pressure_kpa: Tuple[float, ...]
    occlusion: Tuple[float, ...]


@dataclass(frozen=True)
class IdentifyOptions(_Result):
    """How :func:`rispa.identify` fitted."""

    input: str
    plateau_secs: float
    window_secs: float
    linear_min_pressure_pa: float
    min_linear_plateaus: int


@dataclass(frozen=True)
class SpaIdentification(_Result):
    """What was identified for one SPA (gain per kPa, times in s, SI parameters)."""

    spa: int
    linear_plateaus: int
    falling_plateaus: int
    static_gain_per_kpa: Estimate
    rest_occlusion: Estimate
    linear_rms: float
    nonlinear_map: MapPoints
    time_constant_secs: Estimate
    valve_time_constant_secs: Optional[Estimate]
    dynamic_samples: int
    stiffness_n_per_m: float
    damping_n_s_per_m: float
    rest_displacement_m: float
    fit_percent: float
    fit_percent_linear: float
    default_fit_percent: float


@dataclass(frozen=True)
class IdentifyResult(_Result):
    """The identified model (what ``rispa identify --json`` prints); ``params`` is the file's content."""

    recordings: Tuple[str, ...]
    n_spas: int
    options: IdentifyOptions
    estimation_segments: int
    validation_segments: int
    validation: str
    spas: Tuple[SpaIdentification, ...]
    fixed: Tuple[FixedParameter, ...]
    params: dict[str, Any]
    warnings: Tuple[str, ...]
    path: Optional[str]


__all__ = [
    "AnalysisOptions",
    "AnalysisResult",
    "CalibrationResult",
    "Estimate",
    "FixedParameter",
    "IdentifyOptions",
    "IdentifyResult",
    "MapPoints",
    "SpaIdentification",
    "FaultRecord",
    "VentCheck",
    "JitterStats",
    "ReplayResult",
    "RigIdentity",
    "SensorCalibration",
    "SignalStats",
    "SpaCalibration",
    "SpaRow",
    "StaircasePoint",
    "StaircaseSettings",
]

"""rispa: ring-shaped soft pneumatic actuators (RiSPA) from Python.

Model a ring of soft bellows actuators (SPAs) as mass-spring-dampers, design
its LQR from the continuous algebraic Riccati equation, simulate the closed
loop and keep the offline pressure signals as an MCAP trajectory file.

Units: SI inside (matrices of :class:`Ring` are in m, s, Pa); at the edges
every argument and array name says its unit (``pressure_kpa``,
``duration_secs``, ``rate_hz``, ``displacement_mm``, ``velocity_mm_s``,
``tip_width_mm``); ``occlusion`` is the radial ratio q/R0 of each SPA, 0
(relaxed) to 1 (tip at the centre).

Errors: every exception is a :class:`RispaError`. Bad arguments raise
:class:`InvalidInputError`, also a ``ValueError``; numerical failures (no
stabilizing Riccati solution, divergence) raise :class:`SolverError`, also a
``numpy.linalg.LinAlgError`` (which is a ``ValueError``), as SciPy's
Riccati solvers do; files that cannot be opened raise :class:`FileError`
(an ``OSError``; :class:`MissingFileError` is also a ``FileNotFoundError``),
and files that are not rispa trajectories :class:`InvalidFileError`. Both
file errors are ``ValueError`` too, so ``except ValueError`` catches every
bad input.

Examples
--------
>>> import numpy as np, rispa
>>> ring = rispa.Ring(spas=5)
>>> K, S, E = rispa.lqr(ring.A, ring.B, np.eye(10), np.eye(5))
>>> bool(np.all(E.real < 0))
True
>>> run = rispa.generate_symmetric(0.8)
>>> run.occlusion.shape
(201, 5)
"""

from __future__ import annotations

import functools
from typing import Any, Callable

from . import _rispa
from .results import (
    AnalysisOptions,
    AnalysisResult,
    CalibrationResult,
    Estimate,
    FaultRecord,
    FixedParameter,
    IdentifyOptions,
    IdentifyResult,
    JitterStats,
    MapPoints,
    ReplayResult,
    RigIdentity,
    SensorCalibration,
    SignalStats,
    SpaCalibration,
    SpaIdentification,
    SpaRow,
    StaircasePoint,
    StaircaseSettings,
    VentCheck,
    _Result,
)
from ._rispa import (
    FileError,
    GenerateOptions,
    InvalidFileError,
    InvalidInputError,
    MissingFileError,
    MockRig,
    Recording,
    Ring,
    RispaError,
    SolverError,
    Trajectory,
    __version__,
    care,
    dare,
    dlqr,
    dlyap,
    generate_asymmetric,
    generate_custom,
    generate_peristaltic,
    generate_symmetric,
    lqr,
    lyap,
    max_spas_that_fit,
    read,
    read_targets,
    recover,
    write,
    write_trajectory,
)
from ._display import attach_plot_methods

# Trajectory.plot() and Recording.plot() (rispa.plot, matplotlib).
attach_plot_methods(Trajectory, Recording)

#: Another name for :class:`Ring`, after the Rust type ``RingModel``.
RingModel = Ring

#: Every user-facing default by name (SI units in the names), from the
#: library's one table; the signatures and the CLI's flags read the same table.
DEFAULTS = dict(_rispa.DEFAULTS)


def _returning(result: type[_Result], native: Callable[..., Any]) -> Callable[..., Any]:
    """`native` with its result wrapped in `result` (signature and docs kept)."""

    @functools.wraps(native)
    def call(*args: Any, **kwargs: Any) -> Any:
        return result.from_dict(native(*args, **kwargs))

    return call


replay = _returning(ReplayResult, _rispa.replay)
calibrate = _returning(CalibrationResult, _rispa.calibrate)
analyze = _returning(AnalysisResult, _rispa.analyze)
identify = _returning(IdentifyResult, _rispa.identify)

_GENERATORS: dict[str, Callable[..., Trajectory]] = {
    "symmetric": generate_symmetric,
    "asymmetric": generate_asymmetric,
    "peristaltic": generate_peristaltic,
    "custom": generate_custom,
}


def generate(kind: str, *args: Any, **kwargs: Any) -> Trajectory:
    """Generate a scenario by name.

    ``generate("symmetric", 0.8)`` is ``generate_symmetric(0.8)``, and so on
    for ``"asymmetric"``, ``"peristaltic"`` and ``"custom"``.

    Parameters
    ----------
    kind : str
        ``"symmetric"``, ``"asymmetric"``, ``"peristaltic"`` or ``"custom"``.
    *args, **kwargs
        The arguments of the matching ``generate_<kind>`` function.

    Returns
    -------
    Trajectory

    Raises
    ------
    InvalidInputError
        An unknown ``kind``, or what the generator raises.
    """
    try:
        generator = _GENERATORS[kind]
    except (KeyError, TypeError):
        known = ", ".join(repr(k) for k in _GENERATORS)
        raise InvalidInputError(f"kind: {kind!r} is not a scenario; give one of {known}") from None
    return generator(*args, **kwargs)


__all__ = [
    "AnalysisOptions",
    "AnalysisResult",
    "CalibrationResult",
    "DEFAULTS",
    "Estimate",
    "FaultRecord",
    "FileError",
    "FixedParameter",
    "GenerateOptions",
    "IdentifyOptions",
    "IdentifyResult",
    "MapPoints",
    "SpaIdentification",
    "JitterStats",
    "ReplayResult",
    "RigIdentity",
    "SensorCalibration",
    "SignalStats",
    "SpaCalibration",
    "SpaRow",
    "StaircasePoint",
    "StaircaseSettings",
    "InvalidFileError",
    "InvalidInputError",
    "MissingFileError",
    "MockRig",
    "Recording",
    "Ring",
    "RingModel",
    "RispaError",
    "SolverError",
    "Trajectory",
    "VentCheck",
    "__version__",
    "analyze",
    "calibrate",
    "care",
    "identify",
    "dare",
    "dlqr",
    "dlyap",
    "generate",
    "generate_asymmetric",
    "generate_custom",
    "generate_peristaltic",
    "generate_symmetric",
    "lqr",
    "lyap",
    "max_spas_that_fit",
    "read",
    "recover",
    "read_targets",
    "replay",
    "write",
    "write_trajectory",
]

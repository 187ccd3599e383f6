"""Type stubs of the native module ``rispa._rispa`` (see ``rispa`` for the docs).

Units are in the names: ``_kpa`` kilopascal, ``_mm`` millimetre, ``_mm_s``
mm/s, ``_secs`` second, ``_hz`` hertz, ``_ns`` nanoseconds since the Unix
epoch, ``_rad`` radian, ``_cpm`` cycles per minute; ``occlusion`` is a ratio
0..1. Matrices of :class:`Ring` and of the solvers are SI.
"""

import os
import pathlib
from collections.abc import Mapping, Sequence
from typing import Any, Optional, Union, final

import numpy as np
import numpy.typing as npt

__version__: str

_Float = np.float64
_FloatArray = npt.NDArray[np.float64]
_ComplexArray = npt.NDArray[np.complex128]
_BoolArray = npt.NDArray[np.bool_]
_ArrayLike = npt.ArrayLike
_Path = Union[str, "os.PathLike[str]"]
_Occlusion = Union[float, str]
_Params = Union[None, Mapping[str, Any], _Path, "Ring"]
_Seed = Optional[int]

class RispaError(Exception):
    """Base class of every error rispa raises."""

class InvalidInputError(RispaError, ValueError):
    """An argument had the wrong shape, type or value; the message names it."""

class InvalidFileError(InvalidInputError):
    """A file that is not a usable rispa trajectory (not MCAP, foreign, truncated, corrupt)."""

class SolverError(RispaError, np.linalg.LinAlgError):
    """A numerical method failed (no stabilizing Riccati solution, divergence, ...)."""

class FileError(RispaError, OSError, ValueError):
    """The operating system refused to open, read or write a file."""

class MissingFileError(FileError, FileNotFoundError):
    """A file, or the directory it should be written in, does not exist."""

@final
class Ring:
    """A ring of soft pneumatic actuators (SPAs) and its linear model."""

    def __init__(self, spas: Optional[int] = None, params: _Params = None, seed: _Seed = 0) -> None: ...
    @property
    def A(self) -> _FloatArray:
        """State matrix, shape (2n, 2n) (SI)."""
    @property
    def B(self) -> _FloatArray:
        """Input matrix, shape (2n, n) (m/(s²·Pa))."""
    @property
    def C(self) -> _FloatArray:
        """Output matrix, shape (n, 2n): y = q (m)."""
    @property
    def D(self) -> _FloatArray:
        """Feed-through matrix, shape (n, n), zero."""
    @property
    def drift(self) -> _FloatArray:
        """Constant drift w of dx/dt = Ax + Bu + w, shape (2n,)."""
    @property
    def nstates(self) -> int: ...
    @property
    def ninputs(self) -> int: ...
    @property
    def noutputs(self) -> int: ...
    @property
    def n_spas(self) -> int: ...
    @property
    def params(self) -> dict[str, Any]:
        """Every parameter of the ring (SI units); accepted back as ``params``."""
    @property
    def lumen_radius_mm(self) -> float: ...
    @property
    def tip_width_mm(self) -> float: ...
    @property
    def pressure_range_kpa(self) -> tuple[float, float]: ...
    @property
    def spa_angles_rad(self) -> _FloatArray: ...
    def static_occlusion(self, pressure_kpa: _ArrayLike) -> _FloatArray:
        """Static occlusion per SPA under constant pressures: shape (n,) or (k, n)."""
    def hold_pressure_kpa(self, occlusion: _ArrayLike) -> _FloatArray:
        """Pressure (kPa) that holds an occlusion at rest: shape (n,) or (k, n)."""
    def holdable_occlusion_range(self) -> _FloatArray:
        """Lowest and highest holdable occlusion per SPA, shape (n, 2)."""
    def area_occlusion(self, occlusion: _ArrayLike) -> Union[float, _FloatArray]:
        """Area occlusion 1 - A/A0 of the lumen polygon (NaN for n < 3)."""
    def weights(self) -> tuple[_FloatArray, _FloatArray]:
        """The LQR weights (Q, R) of the ring's controller parameters."""
    def lqr(self) -> tuple[_FloatArray, _FloatArray, _ComplexArray]:
        """(K, S, E) of the ring with its own weights."""
    def max_spas_that_fit(self, occlusion: _Occlusion, tip_width_mm: Optional[float] = None) -> int: ...

@final
class Trajectory:
    """Samples at the output rate (one row each) plus events."""

    @staticmethod
    def from_arrays(
        time_secs: _ArrayLike,
        reference_occlusion: _ArrayLike,
        pressure_kpa: _ArrayLike,
        *,
        occlusion: Optional[_ArrayLike] = None,
        displacement_mm: Optional[_ArrayLike] = None,
        velocity_mm_s: Optional[_ArrayLike] = None,
        reference_displacement_mm: Optional[_ArrayLike] = None,
        clamped: Optional[_ArrayLike] = None,
        events: Optional[Sequence[Mapping[str, Any]]] = None,
        rate_hz: Optional[float] = None,
        params: _Params = None,
        seed: _Seed = 0,
    ) -> "Trajectory": ...
    @property
    def time_secs(self) -> _FloatArray:
        """Shape (N,)."""
    @property
    def reference_occlusion(self) -> _FloatArray:
        """Shape (N, n)."""
    @property
    def reference_displacement_mm(self) -> _FloatArray: ...
    @property
    def pressure_kpa(self) -> _FloatArray: ...
    @property
    def clamped(self) -> _BoolArray: ...
    @property
    def displacement_mm(self) -> _FloatArray: ...
    @property
    def velocity_mm_s(self) -> _FloatArray: ...
    @property
    def occlusion(self) -> _FloatArray: ...
    @property
    def area_occlusion(self) -> _FloatArray:
        """Shape (N,)."""
    @property
    def events(self) -> list[dict[str, Any]]:
        """Dicts with ``time_secs``, ``kind``, ``spa`` and ``message``."""
    @property
    def n_spas(self) -> int: ...
    @property
    def rate_hz(self) -> float: ...
    @property
    def duration_secs(self) -> float: ...
    @property
    def lumen_radius_mm(self) -> float: ...
    @property
    def spa_angles_rad(self) -> _FloatArray: ...
    @property
    def metadata(self) -> dict[str, str]: ...
    def summary(self) -> list[dict[str, Any]]: ...
    def plot(self, *, title: Optional[str] = None) -> Any:
        """Occlusion and pressure per SPA (:func:`rispa.plot.trajectory`; needs ``rispa[plot]``)."""
    def write(
        self,
        path: _Path,
        *,
        start_time_ns: Optional[int] = None,
        metadata: Optional[Mapping[str, Any]] = None,
        attachments: Optional[Sequence[tuple[str, str, Union[bytes, str]]]] = None,
    ) -> pathlib.Path: ...
    def __len__(self) -> int: ...

@final
class Recording:
    """A trajectory file read back: numpy arrays per topic, one row per message."""

    @property
    def path(self) -> pathlib.Path: ...
    @property
    def metadata(self) -> dict[str, dict[str, str]]: ...
    @property
    def attachments(self) -> list[dict[str, Any]]: ...
    @property
    def topic_counts(self) -> dict[str, int]: ...
    @property
    def start_time_ns(self) -> int: ...
    @property
    def message_start_time_ns(self) -> Optional[int]: ...
    @property
    def message_end_time_ns(self) -> Optional[int]: ...
    @property
    def duration_secs(self) -> float: ...
    @property
    def n_spas(self) -> Optional[int]: ...
    @property
    def lumen_radius_mm(self) -> Optional[float]: ...
    @property
    def spa_angles_rad(self) -> Optional[_FloatArray]: ...
    @property
    def scene_count(self) -> int: ...
    @property
    def has_summary(self) -> bool: ...
    @property
    def repeats(self) -> list[int]: ...
    @property
    def reference(self) -> dict[str, npt.NDArray[Any]]: ...
    @property
    def command(self) -> dict[str, npt.NDArray[Any]]: ...
    @property
    def state(self) -> dict[str, npt.NDArray[Any]]: ...
    @property
    def truth(self) -> dict[str, npt.NDArray[Any]]: ...
    @property
    def sensors(self) -> dict[str, npt.NDArray[Any]]: ...
    @property
    def log(self) -> list[dict[str, Any]]: ...
    @property
    def events(self) -> list[dict[str, Any]]: ...
    def to_trajectory(self) -> Trajectory: ...
    def plot(self, **kwargs: Any) -> Any:
        """:func:`rispa.plot.recording` for a rig recording, else :func:`rispa.plot.trajectory` (needs ``rispa[plot]``)."""

def care(
    A: _ArrayLike,
    B: _ArrayLike,
    Q: _ArrayLike,
    R: Optional[_ArrayLike] = None,
    S: Optional[_ArrayLike] = None,
) -> tuple[_FloatArray, _ComplexArray, _FloatArray]:
    """(X, L, G): solution, closed-loop eigenvalues, gain (python-control's order)."""

def lqr(
    A: _ArrayLike,
    B: _ArrayLike,
    Q: _ArrayLike,
    R: Optional[_ArrayLike] = None,
    N: Optional[_ArrayLike] = None,
) -> tuple[_FloatArray, _FloatArray, _ComplexArray]:
    """(K, S, E): gain, solution, closed-loop eigenvalues (python-control's order)."""

def dare(
    A: _ArrayLike,
    B: _ArrayLike,
    Q: _ArrayLike,
    R: Optional[_ArrayLike] = None,
    S: Optional[_ArrayLike] = None,
) -> tuple[_FloatArray, _ComplexArray, _FloatArray]:
    """(X, L, G) of the discrete-time Riccati equation (python-control's order)."""

def dlqr(
    A: _ArrayLike,
    B: _ArrayLike,
    Q: _ArrayLike,
    R: Optional[_ArrayLike] = None,
    N: Optional[_ArrayLike] = None,
) -> tuple[_FloatArray, _FloatArray, _ComplexArray]:
    """(K, S, E) of the discrete-time LQR (python-control's order)."""

def lyap(A: _ArrayLike, Q: _ArrayLike, C: Optional[_ArrayLike] = None) -> _FloatArray:
    """AX + XAᵀ + Q = 0, or AX + XQ + C = 0 with C."""

def dlyap(A: _ArrayLike, Q: _ArrayLike, C: Optional[_ArrayLike] = None) -> _FloatArray:
    """AXAᵀ - X + Q = 0, or AXQᵀ - X + C = 0 with C."""

def max_spas_that_fit(
    occlusion: _Occlusion,
    tip_width_mm: Optional[float] = 5.8,
    lumen_radius_mm: Optional[float] = 25.0,
) -> int: ...
def generate_symmetric(
    occlusion: _Occlusion,
    *,
    spas: Optional[int] = None,
    duration_secs: Optional[float] = None,
    rate_hz: Optional[float] = 20.0,
    params: _Params = None,
    seed: _Seed = 0,
    initial_occlusion: Union[None, _Occlusion, Sequence[_Occlusion]] = None,
    max_step_secs: Optional[float] = None,
) -> Trajectory: ...
def generate_asymmetric(
    occlusions: Union[str, Sequence[_Occlusion], _ArrayLike],
    *,
    spas: Optional[int] = None,
    duration_secs: Optional[float] = None,
    rate_hz: Optional[float] = 20.0,
    params: _Params = None,
    seed: _Seed = 0,
    initial_occlusion: Union[None, _Occlusion, Sequence[_Occlusion]] = None,
    max_step_secs: Optional[float] = None,
) -> Trajectory: ...
def generate_peristaltic(
    amplitude: _Occlusion,
    *,
    frequency_cpm: Optional[float] = 3.0,
    cycles: Optional[float] = 1.0,
    baseline: Optional[_Occlusion] = 0.2,
    spas: Optional[int] = None,
    duration_secs: Optional[float] = None,
    rate_hz: Optional[float] = 20.0,
    params: _Params = None,
    seed: _Seed = 0,
    initial_occlusion: Union[None, _Occlusion, Sequence[_Occlusion]] = None,
    max_step_secs: Optional[float] = None,
) -> Trajectory: ...
def generate_custom(
    times_secs: _ArrayLike,
    occlusions: _ArrayLike,
    *,
    spas: Optional[int] = None,
    duration_secs: Optional[float] = None,
    rate_hz: Optional[float] = 20.0,
    params: _Params = None,
    seed: _Seed = 0,
    initial_occlusion: Union[None, _Occlusion, Sequence[_Occlusion]] = None,
    max_step_secs: Optional[float] = None,
) -> Trajectory: ...
def read_targets(path: _Path) -> tuple[_FloatArray, _FloatArray]: ...
def read(path: _Path) -> Recording: ...
def write(
    path: _Path,
    trajectory: Trajectory,
    *,
    start_time_ns: Optional[int] = None,
    metadata: Optional[Mapping[str, Any]] = None,
    attachments: Optional[Sequence[tuple[str, str, Union[bytes, str]]]] = None,
) -> pathlib.Path: ...
def write_trajectory(
    path: _Path,
    time_secs: _ArrayLike,
    reference_occlusion: _ArrayLike,
    pressure_kpa: _ArrayLike,
    *,
    occlusion: Optional[_ArrayLike] = None,
    displacement_mm: Optional[_ArrayLike] = None,
    velocity_mm_s: Optional[_ArrayLike] = None,
    reference_displacement_mm: Optional[_ArrayLike] = None,
    clamped: Optional[_ArrayLike] = None,
    events: Optional[Sequence[Mapping[str, Any]]] = None,
    rate_hz: Optional[float] = None,
    params: _Params = None,
    seed: _Seed = 0,
    start_time_ns: Optional[int] = None,
    metadata: Optional[Mapping[str, Any]] = None,
    attachments: Optional[Sequence[tuple[str, str, Union[bytes, str]]]] = None,
) -> pathlib.Path: ...

@final
class MockRig:
    def __init__(
        self, spas: int = 5, seed: int = 0, faults: Optional[Sequence[str]] = None
    ) -> None: ...
    @property
    def spas(self) -> int: ...
    @property
    def seed(self) -> int: ...
    @property
    def faults(self) -> list[str]: ...

def replay(
    trajectory_path: _Path,
    output_path: _Path,
    *,
    rig: Optional[MockRig] = None,
    repeats: int = 1,
    closed_loop: bool = False,
    calibration: Optional[_Path] = None,
    speed: Union[str, float, None] = "max",
    seed: int = 0,
) -> dict[str, Any]: ...
def calibrate(
    output_path: _Path,
    *,
    rig: Optional[MockRig] = None,
    seed: int = 0,
    speed: Union[str, float, None] = "max",
) -> dict[str, Any]: ...
def analyze(recording_path: _Path) -> dict[str, Any]: ...

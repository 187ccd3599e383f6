"""Type stubs of the native module ``rispa._rispa`` (see ``rispa`` for the docs).

Units are in the names: ``_kpa`` kilopascal, ``_mm`` millimetre, ``_mm_s``
mm/s, ``_secs`` second, ``_hz`` hertz, ``_ns`` nanoseconds since the Unix
epoch, ``_rad`` radian, ``_cpm`` cycles per minute; ``occlusion`` is a ratio
0..1. Matrices of :class:`Ring` and of the solvers are SI.
"""

import os
import pathlib
from collections.abc import Mapping, Sequence
from typing import Any, BinaryIO, ClassVar, Optional, Protocol, Union, final, overload

import numpy as np
import numpy.typing as npt

#: What ``from rispa._rispa import *`` gives (stubtest checks it against the module).
__all__ = [
    "DEFAULTS",
    "FileError",
    "GenerateOptions",
    "InvalidFileError",
    "InvalidInputError",
    "MissingFileError",
    "MockRig",
    "Recording",
    "Ring",
    "RispaError",
    "SolverError",
    "Trajectory",
    "analyze",
    "calibrate",
    "care",
    "dare",
    "dlqr",
    "dlyap",
    "generate_asymmetric",
    "generate_custom",
    "generate_peristaltic",
    "generate_symmetric",
    "identify",
    "lqr",
    "lyap",
    "max_spas_that_fit",
    "read",
    "read_targets",
    "recover",
    "replay",
    "write",
    "write_trajectory",
    "__version__",
]

__version__: str
DEFAULTS: dict[str, Union[int, float]]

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
    """An argument had the wrong shape, type or value; the message names it.

    Also a ``ValueError``.
    """

class InvalidFileError(InvalidInputError):
    """A file could be opened but is not a usable rispa trajectory (not MCAP, foreign topics, truncated or corrupt).

    Also a ``ValueError``.
    """

class SolverError(RispaError, np.linalg.LinAlgError):
    """A numerical method failed: no stabilizing Riccati solution (not stabilizable, not detectable, eigenvalues on the imaginary axis), an ill-conditioned basis, no convergence, an unstable closed loop or a diverging simulation.

    Also a ``numpy.linalg.LinAlgError`` (and so a ``ValueError``), the class SciPy's Riccati solvers raise.
    """

class FileError(RispaError, OSError, ValueError):
    """The operating system refused to open, read or write a file.

    Also an ``OSError`` (``errno``, ``strerror`` and ``filename`` are set) and a ``ValueError``.
    """

class MissingFileError(FileError, FileNotFoundError):
    """A file (or the directory it should be written in) does not exist.

    Also a ``FileNotFoundError`` and a ``ValueError``.
    """

@final
class Ring:
    """A ring of soft pneumatic actuators (SPAs) and its linear model.

    Parameters
    ----------
    spas : int, optional
        Number of SPAs (at least 1). Default: the count of ``params`` when it
        fixes one, else 5 (the paper's ring).
    params : dict, str, os.PathLike or Ring, optional
        Overrides of the documented defaults: a dict shaped like the TOML
        parameter file (``ring``, ``spa``, ``spa_override``, ``valve``,
        ``controller``, ``fabrication_spread``; every value SI), a complete
        parameter dict as :attr:`params` returns it, a path to a TOML file, or
        another ``Ring``.
    seed : int, optional
        Seed of the fabrication spread (used only when ``fabrication_spread``
        is set). Default 0.

    Raises
    ------
    InvalidInputError
        ``spas`` below 1, or a parameter that is not finite or not physical
        (the message names it, e.g. ``spa[0].mass_kg``).
    MissingFileError
        A parameter file that does not exist.

    Notes
    -----
    The state is ``x = [q_1..q_n, dq_1..dq_n]`` (m, m/s): the radial inward
    displacement of each tip and its velocity; the input ``u`` is the gauge
    pressure of each SPA (Pa); the output ``y = q`` (m). All matrices are SI.

    Examples
    --------
    >>> import rispa
    >>> ring = rispa.Ring()
    >>> ring.A.shape, ring.B.shape
    ((10, 10), (10, 5))
    """

    def __new__(cls, spas: Optional[int] = None, params: _Params = None, seed: _Seed = 0) -> Ring:
        """A ring of soft pneumatic actuators (SPAs) and its linear model.

        Parameters
        ----------
        spas : int, optional
            Number of SPAs (at least 1). Default: the count of ``params`` when it
            fixes one, else 5 (the paper's ring).
        params : dict, str, os.PathLike or Ring, optional
            Overrides of the documented defaults: a dict shaped like the TOML
            parameter file (``ring``, ``spa``, ``spa_override``, ``valve``,
            ``controller``, ``fabrication_spread``; every value SI), a complete
            parameter dict as :attr:`params` returns it, a path to a TOML file, or
            another ``Ring``.
        seed : int, optional
            Seed of the fabrication spread (used only when ``fabrication_spread``
            is set). Default 0.

        Raises
        ------
        InvalidInputError
            ``spas`` below 1, or a parameter that is not finite or not physical
            (the message names it, e.g. ``spa[0].mass_kg``).
        MissingFileError
            A parameter file that does not exist.

        Notes
        -----
        The state is ``x = [q_1..q_n, dq_1..dq_n]`` (m, m/s): the radial inward
        displacement of each tip and its velocity; the input ``u`` is the gauge
        pressure of each SPA (Pa); the output ``y = q`` (m). All matrices are SI.

        Examples
        --------
        >>> import rispa
        >>> ring = rispa.Ring()
        >>> ring.A.shape, ring.B.shape
        ((10, 10), (10, 5))
        """
    @property
    def A(self) -> _FloatArray:
        """State matrix A (2n × 2n; 1/s² in the lower-left block, 1/s in the lower-right)."""
    @property
    def B(self) -> _FloatArray:
        """Input matrix B (2n × n; m/(s²·Pa))."""
    @property
    def C(self) -> _FloatArray:
        """Output matrix C (n × 2n): y = q (m)."""
    @property
    def D(self) -> _FloatArray:
        """Feed-through matrix D (n × n, zero)."""
    @property
    def drift(self) -> _FloatArray:
        """The constant drift w of dx/dt = Ax + Bu + w (m/s, m/s²) that the rest displacement adds."""
    @property
    def nstates(self) -> int:
        """Number of states (2n)."""
    @property
    def ninputs(self) -> int:
        """Number of inputs (n pressures)."""
    @property
    def noutputs(self) -> int:
        """Number of outputs (n displacements)."""
    @property
    def n_spas(self) -> int:
        """Number of SPAs n."""
    @property
    def params(self) -> dict[str, Any]:
        """Every parameter of the ring as a dict (SI units)."""
    @property
    def lumen_radius_mm(self) -> float:
        """Relaxed lumen radius R0 (mm)."""
    @property
    def tip_width_mm(self) -> float:
        """Effective tip width of a bellows (mm)."""
    @property
    def pressure_range_kpa(self) -> tuple[float, float]:
        """Valve range (lowest, highest) gauge pressure (kPa)."""
    @property
    def spa_angles_rad(self) -> _FloatArray:
        """Angle of each SPA in the fixed frame (rad); SPA 0 on +X by default."""
    def static_occlusion(self, pressure_kpa: _ArrayLike) -> _FloatArray:
        """Static occlusion ratio under constant pressures.

        Parameters
        ----------
        pressure_kpa : float or array_like
            Gauge pressure (kPa): one value for every SPA, shape (n,), or (k, n)
            for k pressure sets.

        Returns
        -------
        numpy.ndarray
            Occlusion ratio q/R0 per SPA, shape (n,) or (k, n). Not clipped:
            above 1 means the tip would pass the centre.
        """
    def hold_pressure_kpa(self, occlusion: _ArrayLike) -> _FloatArray:
        """Gauge pressure that holds the ring at rest at an occlusion.

        Parameters
        ----------
        occlusion : float or array_like
            Occlusion ratio in 0..1: one value for every SPA, shape (n,) or (k, n).

        Returns
        -------
        numpy.ndarray
            Pressure (kPa) per SPA, shape (n,) or (k, n). It may lie outside the
            valve range (see :attr:`pressure_range_kpa`).
        """
    def holdable_occlusion_range(self) -> _FloatArray:
        """Occlusion range each SPA can hold at rest inside the valve range.

        Returns
        -------
        numpy.ndarray
            Shape (n, 2): lowest and highest holdable occlusion ratio per SPA.
        """
    def area_occlusion(self, occlusion: _ArrayLike) -> Union[float, _FloatArray]:
        """Area occlusion 1 - A/A0 of the lumen polygon through the tips.

        Parameters
        ----------
        occlusion : float or array_like
            Radial occlusion ratio per SPA: one value, shape (n,) or (k, n).

        Returns
        -------
        float or numpy.ndarray
            The area metric (a float, or shape (k,)); NaN for fewer than 3 SPAs.
        """
    def weights(self) -> tuple[_FloatArray, _FloatArray]:
        """The LQR weights (Q, R) of the ring's controller parameters (Bryson's rule).

        Returns
        -------
        Q : numpy.ndarray
            State weight, shape (2n, 2n) (1/m², s²/m²).
        R : numpy.ndarray
            Input weight, shape (n, n) (1/Pa²).
        """
    def lqr(self) -> tuple[_FloatArray, _FloatArray, _ComplexArray]:
        """The LQR of the ring with its own weights (see :meth:`weights`).

        Returns
        -------
        K : numpy.ndarray
            Gain, shape (n, 2n) (Pa/m, Pa·s/m); the control law is u = -K x.
        S : numpy.ndarray
            Stabilizing solution of the Riccati equation, shape (2n, 2n).
        E : numpy.ndarray
            Closed-loop eigenvalues of A - B K (1/s), complex, shape (2n,).

        Raises
        ------
        SolverError
            When the Riccati equation has no stabilizing solution.
        """
    def max_spas_that_fit(self, occlusion: _Occlusion, tip_width_mm: Optional[float] = None) -> int:
        """How many SPAs of this ring's tip width fit side by side at an occlusion.

        Parameters
        ----------
        occlusion : float or str
            Occlusion ratio in 0..1 (or text such as ``"80%"``).
        tip_width_mm : float, optional
            Effective tip width (mm); default the ring's own.

        Returns
        -------
        int
        """

@final
class Trajectory:
    """A trajectory: one row per sample at the output rate, plus events.

    Made by the ``generate_*`` functions, :meth:`from_arrays` or
    :meth:`Recording.to_trajectory`. Every array property returns a new
    float64 numpy array (``clamped``: bool) with one row per sample and one
    column per SPA; the unit is in the name (occlusion is a 0..1 ratio of the
    relaxed lumen radius, ``q / R0``).
    """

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
    ) -> "Trajectory":
        """staticmethod(function) -> method

        Convert a function to be a static method.

        A static method does not receive an implicit first argument.
        To declare a static method, use this idiom:

             class C:
                 @staticmethod
                 def f(arg1, arg2, argN):
                     ...

        It can be called either on the class (e.g. C.f()) or on an instance
        (e.g. C().f()). Both the class and the instance are ignored, and
        neither is passed implicitly as the first argument to the method.

        Static methods in Python are similar to those found in Java or C++.
        For a more advanced concept, see the classmethod builtin.
        """
    @property
    def time_secs(self) -> _FloatArray:
        """Time of each sample since the start (s), shape (N,)."""
    @property
    def reference_occlusion(self) -> _FloatArray:
        """Desired occlusion ratio per SPA, shape (N, n)."""
    @property
    def reference_displacement_mm(self) -> _FloatArray:
        """Desired radial inward displacement per SPA (mm), shape (N, n)."""
    @property
    def pressure_kpa(self) -> _FloatArray:
        """Pressure command per SPA after the clamp to the valve range (kPa), shape (N, n)."""
    @property
    def clamped(self) -> _BoolArray:
        """Whether each SPA's command was clamped at each sample, bool, shape (N, n)."""
    @property
    def displacement_mm(self) -> _FloatArray:
        """Radial inward displacement per SPA (mm), shape (N, n)."""
    @property
    def velocity_mm_s(self) -> _FloatArray:
        """Radial inward velocity per SPA (mm/s), shape (N, n)."""
    @property
    def occlusion(self) -> _FloatArray:
        """Occlusion ratio per SPA (q / R0), shape (N, n)."""
    @property
    def area_occlusion(self) -> _FloatArray:
        """Lumen-area occlusion 1 - A/A0 of the polygon through the tips, shape (N,);
        NaN for fewer than 3 SPAs.
        """
    @property
    def events(self) -> list[dict[str, Any]]:
        """Events (start, stop, clamp, fault, vent) as dicts with ``time_secs``,
        ``kind``, ``spa`` (int or None) and ``message``.
        """
    @property
    def n_spas(self) -> int:
        """Number of SPAs n."""
    @property
    def rate_hz(self) -> float:
        """Output rate (Hz)."""
    @property
    def duration_secs(self) -> float:
        """Time from the first to the last sample (s)."""
    @property
    def lumen_radius_mm(self) -> float:
        """Relaxed lumen radius R0 (mm)."""
    @property
    def spa_angles_rad(self) -> _FloatArray:
        """Angle of each SPA in the fixed frame (rad), shape (n,)."""
    @property
    def metadata(self) -> dict[str, str]:
        """The ``rispa`` metadata record written with the file (without the start time)."""
    def summary(self) -> list[dict[str, Any]]:
        """Per-SPA summary: final occlusion and reference, settling time (2 % band,
        s, None if it never settles or the reference keeps moving), RMS
        tracking error and pressure range (kPa).

        Returns
        -------
        list of dict
            One dict per SPA with ``spa``, ``final_occlusion``,
            ``final_reference``, ``last_step_secs``, ``settling_time_secs``,
            ``tracking_rms``, ``pressure_min_kpa``, ``pressure_max_kpa``.
        """
    def plot(self, *, title: Optional[str] = None) -> Any:
        """This trajectory's figure (:func:`rispa.plot.trajectory`): occlusion and pressure per SPA."""
    def write(
        self,
        path: Union[_Path, BinaryIO],
        *,
        start_time_ns: Optional[int] = None,
        metadata: Optional[Mapping[str, Any]] = None,
        attachments: Optional[Sequence[tuple[str, str, Union[bytes, str]]]] = None,
    ) -> Optional[pathlib.Path]:
        """Writes the trajectory to an MCAP file.

        The file holds ``/rispa/reference``, ``/rispa/command``,
        ``/rispa/state``, ``/rispa/scene`` (Foxglove ``SceneUpdate``) and
        ``/rispa/log``, the ``rispa`` metadata record (tool version, model
        parameters, controller, scenario, seed, start time) and the input
        configuration as attachments. A write that fails midway still leaves
        a finished (shorter) file; bad input leaves none.

        Parameters
        ----------
        path : str, os.PathLike or binary file object
            Output file (its directory must exist), or an open binary file to
            write the bytes to.
        start_time_ns : int, optional
            Time of the first sample (ns since the Unix epoch). Default: now.
        metadata : dict, optional
            Extra entries of the ``rispa`` metadata record (values that are
            not strings are stored as JSON).
        attachments : list of (str, str, bytes), optional
            Extra files to attach: name, media type, content.

        Returns
        -------
        pathlib.Path or None
            The file written (None for a file object).

        Raises
        ------
        MissingFileError
            The directory does not exist.
        FileError
            The file cannot be written.
        InvalidInputError
            Bad metadata or attachments, or a path that is a directory, a
            device or another writer's file.
        """
    def to_bytes(self) -> bytes:
        """The MCAP file's bytes (what :meth:`write` would write, started now).

        Returns
        -------
        bytes
        """
    def __len__(self) -> int:
        """Return len(self)."""

@final
class Recording:
    """A trajectory file read back: numpy arrays per topic, metadata, attachments.

    Each topic property (:attr:`reference`, :attr:`command`, :attr:`state`,
    :attr:`truth`, :attr:`sensors`) is a dict of numpy arrays with one row
    per message: ``time_secs`` (s since :attr:`start_time_ns`, shape (N,)),
    ``timestamp_ns`` (ns since the Unix epoch, uint64, shape (N,)), one
    (N, n) array per field of the message (``occlusion``, ``displacement_mm``,
    ``velocity_mm_s``, ``pressure_kpa``, ``clamped``, ``counts``, ``valid``)
    and, in rig recordings, ``repeat`` (int64, shape (N,), -1 where a message
    has none) and ``phase`` (str: ``"rest"``, ``"settle"``, ``"trajectory"`` or ``"release"``,
    ``""`` where a message has none). A topic the file lacks gives arrays with
    no rows.
    """

    @property
    def path(self) -> pathlib.Path:
        """The file read."""
    @property
    def metadata(self) -> dict[str, dict[str, str]]:
        """Every metadata record: record name (``rispa``, ``rispa.ring``, ...) → dict of strings."""
    @property
    def attachments(self) -> list[dict[str, Any]]:
        """Attachments as dicts with ``name``, ``media_type``, ``log_time_ns`` and ``data`` (bytes)."""
    @property
    def topic_counts(self) -> dict[str, int]:
        """Message count per topic (every channel of the file, foreign ones too)."""
    @property
    def start_time_ns(self) -> int:
        """Time zero of the file (ns since the Unix epoch)."""
    @property
    def message_start_time_ns(self) -> Optional[int]:
        """Log time of the earliest message (ns since the Unix epoch), None for an empty file."""
    @property
    def message_end_time_ns(self) -> Optional[int]:
        """Log time of the latest message (ns since the Unix epoch), None for an empty file."""
    @property
    def duration_secs(self) -> float:
        """Time from the first to the last message (s)."""
    @property
    def n_spas(self) -> Optional[int]:
        """SPA count n shared by every array of the file (None if no message says)."""
    @property
    def lumen_radius_mm(self) -> Optional[float]:
        """Relaxed lumen radius R0 from the ``rispa.ring`` record (mm), or None."""
    @property
    def spa_angles_rad(self) -> Optional[_FloatArray]:
        """SPA angles from the ``rispa.ring`` record (rad), or None."""
    @property
    def scene_count(self) -> int:
        """Number of ``/rispa/scene`` messages (they are not decoded)."""
    @property
    def has_summary(self) -> bool:
        """Whether the file had a summary section (indexes)."""
    @property
    def repeats(self) -> list[int]:
        """The distinct ``repeat`` indices in the file, sorted (empty for generated files)."""
    @property
    def reference(self) -> dict[str, npt.NDArray[Any]]:
        """``/rispa/reference``: ``time_secs``, ``timestamp_ns``, ``occlusion``, ``displacement_mm``."""
    @property
    def command(self) -> dict[str, npt.NDArray[Any]]:
        """``/rispa/command``: ``time_secs``, ``timestamp_ns``, ``pressure_kpa``."""
    @property
    def state(self) -> dict[str, npt.NDArray[Any]]:
        """``/rispa/state``: ``time_secs``, ``timestamp_ns``, ``occlusion``,
        ``displacement_mm``, ``velocity_mm_s``, ``pressure_kpa`` (applied), ``clamped``.
        """
    @property
    def truth(self) -> dict[str, npt.NDArray[Any]]:
        """``/rispa/truth`` (mock-rig ground truth): the fields of :attr:`state`."""
    @property
    def sensors(self) -> dict[str, npt.NDArray[Any]]:
        """``/rispa/sensors``: ``time_secs``, ``timestamp_ns``, ``counts`` (uint32),
        ``occlusion`` (calibrated), ``pressure_kpa`` (valve feedback), ``valid`` (bool).
        """
    @property
    def log(self) -> list[dict[str, Any]]:
        """``/rispa/log`` lines as dicts: ``time_secs``, ``timestamp_ns``,
        ``level`` (0 unknown, 1 debug, 2 info, 3 warning, 4 error, 5 fatal),
        ``name``, ``message``, ``file``, ``line``.
        """
    @property
    def events(self) -> list[dict[str, Any]]:
        """The log lines that are rispa events, as :attr:`Trajectory.events` gives them."""
    def to_trajectory(self) -> Trajectory:
        """Rebuilds the :class:`Trajectory` of a file written by rispa.

        Returns
        -------
        Trajectory
            With the file's ``rispa`` metadata and attachments, so that
            :meth:`Trajectory.write` copies the file.

        Raises
        ------
        InvalidFileError
            A file whose reference, command and state messages do not pair
            up into samples (e.g. a rig recording), or without ring geometry.
        """
    def plot(self, **kwargs: Any) -> Any:
        """This file's figure: :func:`rispa.plot.recording` for a rig recording, else :func:`rispa.plot.trajectory`."""

class _System(Protocol):
    """Anything with state-space matrices ``.A`` and ``.B`` (python-control's
    ``StateSpace``, :class:`Ring`); ``.dt`` (0 continuous, True or a period
    discrete) is read where present."""

    @property
    def A(self) -> Any: ...
    @property
    def B(self) -> Any: ...

_Solution = tuple[npt.NDArray[Any], _ComplexArray, npt.NDArray[Any]]
_Method = Optional[str]  # "auto", "schur", "sign", or python-control's "slycot", "scipy"

@overload
def care(
    A: _ArrayLike,
    B: _ArrayLike,
    Q: _ArrayLike,
    R: Optional[_ArrayLike] = None,
    S: Optional[_ArrayLike] = None,
    E: Optional[_ArrayLike] = None,
    stabilizing: bool = True,
    method: _Method = None,
) -> _Solution:
    """Solves the continuous algebraic Riccati equation.

    Finds the stabilizing solution X of
    ``A^T X E + E^T X A - (E^T X B + S) R^-1 (B^T X E + S^T) + Q = 0``
    (E the identity by default), as python-control's ``control.care`` and
    SciPy's ``scipy.linalg.solve_continuous_are(a, b, q, r, e=e, s=s)`` do.
    Complex matrices give the Hermitian equation (with conjugate transposes),
    as SciPy takes them.

    Parameters
    ----------
    sys : object, optional
        In place of A and B: any object with ``.A`` and ``.B`` (a
        python-control ``StateSpace``, a :class:`rispa.Ring`), as in
        ``care(sys, Q, R)``.
    A : array_like
        State matrix, shape (n, n).
    B : array_like
        Input matrix, shape (n, m) (a 1-D array of length n is one column).
    Q : array_like
        State weight, symmetric (Hermitian), shape (n, n); it may be indefinite.
    R : array_like, optional
        Input weight, symmetric (Hermitian) and nonsingular, shape (m, m).
        Default identity.
    S : array_like, optional
        Cross weight, shape (n, m). Default zero.
    E : array_like, optional
        Descriptor matrix of ``E dx/dt = A x + B u``, nonsingular, shape (n, n).
        Default identity.
    stabilizing : bool, optional
        True (default) for the stabilizing solution, False for the
        anti-stabilizing one (closed-loop eigenvalues in the right half-plane).
    method : str, optional
        ``"auto"`` (default: the matrix sign function, the Schur method if it
        fails), ``"schur"`` or ``"sign"``; python-control's ``"slycot"`` and
        ``"scipy"`` select the default.

    Returns
    -------
    X : numpy.ndarray
        Stabilizing solution, shape (n, n), symmetric (Hermitian).
    L : numpy.ndarray
        Closed-loop eigenvalues of A - B G (of the pencil (A - B G, E)),
        complex, shape (n,).
    G : numpy.ndarray
        Gain ``R^-1 (B^T X E + S^T)``, shape (m, n).

    Raises
    ------
    InvalidInputError
        Wrong shapes, non-finite entries, Q or R not symmetric, R or E singular,
        a bad ``stabilizing`` or ``method`` (also a ``ValueError``).
    SolverError
        No stabilizing solution: (A, B) not stabilizable, an undetectable mode on
        the imaginary axis, Hamiltonian eigenvalues on the imaginary axis, an
        ill-conditioned problem or no convergence (also a
        ``numpy.linalg.LinAlgError``). A wrong X is never returned: every
        solution's residual and closed loop are checked.

    Examples
    --------
    >>> import numpy as np, rispa
    >>> X, L, G = rispa.care(np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0]]), np.eye(2))
    >>> bool(np.all(L.real < 0))
    True
    """

@overload
def care(
    sys: _System,
    /,
    Q: _ArrayLike,
    R: Optional[_ArrayLike] = None,
    S: Optional[_ArrayLike] = None,
    E: Optional[_ArrayLike] = None,
    stabilizing: bool = True,
    method: _Method = None,
) -> _Solution:
    """Solves the continuous algebraic Riccati equation.

    Finds the stabilizing solution X of
    ``A^T X E + E^T X A - (E^T X B + S) R^-1 (B^T X E + S^T) + Q = 0``
    (E the identity by default), as python-control's ``control.care`` and
    SciPy's ``scipy.linalg.solve_continuous_are(a, b, q, r, e=e, s=s)`` do.
    Complex matrices give the Hermitian equation (with conjugate transposes),
    as SciPy takes them.

    Parameters
    ----------
    sys : object, optional
        In place of A and B: any object with ``.A`` and ``.B`` (a
        python-control ``StateSpace``, a :class:`rispa.Ring`), as in
        ``care(sys, Q, R)``.
    A : array_like
        State matrix, shape (n, n).
    B : array_like
        Input matrix, shape (n, m) (a 1-D array of length n is one column).
    Q : array_like
        State weight, symmetric (Hermitian), shape (n, n); it may be indefinite.
    R : array_like, optional
        Input weight, symmetric (Hermitian) and nonsingular, shape (m, m).
        Default identity.
    S : array_like, optional
        Cross weight, shape (n, m). Default zero.
    E : array_like, optional
        Descriptor matrix of ``E dx/dt = A x + B u``, nonsingular, shape (n, n).
        Default identity.
    stabilizing : bool, optional
        True (default) for the stabilizing solution, False for the
        anti-stabilizing one (closed-loop eigenvalues in the right half-plane).
    method : str, optional
        ``"auto"`` (default: the matrix sign function, the Schur method if it
        fails), ``"schur"`` or ``"sign"``; python-control's ``"slycot"`` and
        ``"scipy"`` select the default.

    Returns
    -------
    X : numpy.ndarray
        Stabilizing solution, shape (n, n), symmetric (Hermitian).
    L : numpy.ndarray
        Closed-loop eigenvalues of A - B G (of the pencil (A - B G, E)),
        complex, shape (n,).
    G : numpy.ndarray
        Gain ``R^-1 (B^T X E + S^T)``, shape (m, n).

    Raises
    ------
    InvalidInputError
        Wrong shapes, non-finite entries, Q or R not symmetric, R or E singular,
        a bad ``stabilizing`` or ``method`` (also a ``ValueError``).
    SolverError
        No stabilizing solution: (A, B) not stabilizable, an undetectable mode on
        the imaginary axis, Hamiltonian eigenvalues on the imaginary axis, an
        ill-conditioned problem or no convergence (also a
        ``numpy.linalg.LinAlgError``). A wrong X is never returned: every
        solution's residual and closed loop are checked.

    Examples
    --------
    >>> import numpy as np, rispa
    >>> X, L, G = rispa.care(np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0]]), np.eye(2))
    >>> bool(np.all(L.real < 0))
    True
    """
@overload
def lqr(
    A: _ArrayLike,
    B: _ArrayLike,
    Q: _ArrayLike,
    R: Optional[_ArrayLike] = None,
    N: Optional[_ArrayLike] = None,
    *,
    integral_action: Optional[_ArrayLike] = None,
    method: _Method = None,
) -> tuple[_FloatArray, _FloatArray, _ComplexArray]:
    """Linear-quadratic regulator of a continuous-time system.

    Minimises ``integral(x^T Q x + u^T R u + 2 x^T N u) dt`` for
    ``dx/dt = A x + B u`` with ``u = -K x``, as python-control's
    ``control.lqr(A, B, Q, R[, N])`` (or ``lqr(sys, Q, R[, N])``) does, and
    returns the same tuple. A discrete-time system object (``sys.dt`` true or
    positive) gets :func:`dlqr`, as in python-control.

    Parameters
    ----------
    sys : object, optional
        In place of A and B: any object with ``.A`` and ``.B`` (a
        python-control ``StateSpace``, a :class:`rispa.Ring`).
    A : array_like
        State matrix, shape (n, n).
    B : array_like
        Input matrix, shape (n, m) (a 1-D array of length n is one column).
    Q : array_like
        State weight, shape (n, n) (or (n + k, n + k) with k integrators).
    R : array_like, optional
        Input weight, shape (m, m). Default identity.
    N : array_like, optional
        Cross weight, shape (n, m) (or (n + k, m)). Default zero.
    integral_action : array_like, optional (keyword)
        C, shape (k, n): the controller also feeds back the integrals of C x
        (the states are augmented with dz/dt = C x, as in python-control).
    method : str, optional (keyword)
        As for :func:`care`.

    Returns
    -------
    K : numpy.ndarray
        State-feedback gain, shape (m, n) (or (m, n + k)).
    S : numpy.ndarray
        Stabilizing solution of the Riccati equation.
    E : numpy.ndarray
        Closed-loop eigenvalues of A - B K, complex.

    Raises
    ------
    InvalidInputError
        Wrong shapes or invalid weights (also a ``ValueError``).
    SolverError
        No stabilizing solution (also a ``numpy.linalg.LinAlgError``).

    Warns
    -----
    UserWarning
        When the cost [[Q, N], [N^T, R]] is not positive semidefinite: the
        gain then solves the Riccati equation but minimizes no cost.

    See Also
    --------
    care, Ring.lqr
    """

@overload
def lqr(
    sys: _System,
    /,
    Q: _ArrayLike,
    R: Optional[_ArrayLike] = None,
    N: Optional[_ArrayLike] = None,
    *,
    integral_action: Optional[_ArrayLike] = None,
    method: _Method = None,
) -> tuple[_FloatArray, _FloatArray, _ComplexArray]:
    """Linear-quadratic regulator of a continuous-time system.

    Minimises ``integral(x^T Q x + u^T R u + 2 x^T N u) dt`` for
    ``dx/dt = A x + B u`` with ``u = -K x``, as python-control's
    ``control.lqr(A, B, Q, R[, N])`` (or ``lqr(sys, Q, R[, N])``) does, and
    returns the same tuple. A discrete-time system object (``sys.dt`` true or
    positive) gets :func:`dlqr`, as in python-control.

    Parameters
    ----------
    sys : object, optional
        In place of A and B: any object with ``.A`` and ``.B`` (a
        python-control ``StateSpace``, a :class:`rispa.Ring`).
    A : array_like
        State matrix, shape (n, n).
    B : array_like
        Input matrix, shape (n, m) (a 1-D array of length n is one column).
    Q : array_like
        State weight, shape (n, n) (or (n + k, n + k) with k integrators).
    R : array_like, optional
        Input weight, shape (m, m). Default identity.
    N : array_like, optional
        Cross weight, shape (n, m) (or (n + k, m)). Default zero.
    integral_action : array_like, optional (keyword)
        C, shape (k, n): the controller also feeds back the integrals of C x
        (the states are augmented with dz/dt = C x, as in python-control).
    method : str, optional (keyword)
        As for :func:`care`.

    Returns
    -------
    K : numpy.ndarray
        State-feedback gain, shape (m, n) (or (m, n + k)).
    S : numpy.ndarray
        Stabilizing solution of the Riccati equation.
    E : numpy.ndarray
        Closed-loop eigenvalues of A - B K, complex.

    Raises
    ------
    InvalidInputError
        Wrong shapes or invalid weights (also a ``ValueError``).
    SolverError
        No stabilizing solution (also a ``numpy.linalg.LinAlgError``).

    Warns
    -----
    UserWarning
        When the cost [[Q, N], [N^T, R]] is not positive semidefinite: the
        gain then solves the Riccati equation but minimizes no cost.

    See Also
    --------
    care, Ring.lqr
    """
@overload
def dare(
    A: _ArrayLike,
    B: _ArrayLike,
    Q: _ArrayLike,
    R: Optional[_ArrayLike] = None,
    S: Optional[_ArrayLike] = None,
    E: Optional[_ArrayLike] = None,
    stabilizing: bool = True,
    method: _Method = None,
) -> _Solution:
    """Solves the discrete algebraic Riccati equation.

    Finds the stabilizing solution X of
    ``A^T X A - E^T X E - (A^T X B + S) (R + B^T X B)^-1 (B^T X A + S^T) + Q = 0``
    (E the identity by default), as python-control's ``control.dare`` and
    SciPy's ``scipy.linalg.solve_discrete_are(a, b, q, r, e=e, s=s)`` do.
    Complex matrices give the Hermitian equation.

    Parameters
    ----------
    sys : object, optional
        In place of A and B: any object with ``.A`` and ``.B``.
    A : array_like
        State matrix of ``E x[k+1] = A x[k] + B u[k]``, shape (n, n); may be singular.
    B : array_like
        Input matrix, shape (n, m) (a 1-D array of length n is one column).
    Q : array_like
        State weight, symmetric (Hermitian), shape (n, n); it may be indefinite.
    R : array_like, optional
        Input weight, symmetric (Hermitian), shape (m, m); it may be singular
        as long as R + B^T X B is invertible. Default identity.
    S : array_like, optional
        Cross weight, shape (n, m). Default zero.
    E : array_like, optional
        Nonsingular descriptor matrix, shape (n, n). Default identity.
    stabilizing : bool, optional
        True (default) for the stabilizing solution, False for the
        anti-stabilizing one (closed-loop eigenvalues outside the unit circle).
    method : str, optional
        Accepted for python-control's signature; the DARE has one method.

    Returns
    -------
    X : numpy.ndarray
        Stabilizing solution, shape (n, n), symmetric (Hermitian).
    L : numpy.ndarray
        Closed-loop eigenvalues of A - B G (of the pencil (A - B G, E)),
        complex, shape (n,), inside the unit circle.
    G : numpy.ndarray
        Gain ``(R + B^T X B)^-1 (B^T X A + S^T)``, shape (m, n).

    Raises
    ------
    InvalidInputError
        Wrong shapes, non-finite entries, invalid weights or a singular E
        (also a ``ValueError``).
    SolverError
        No stabilizing solution (also a ``numpy.linalg.LinAlgError``).
    """

@overload
def dare(
    sys: _System,
    /,
    Q: _ArrayLike,
    R: Optional[_ArrayLike] = None,
    S: Optional[_ArrayLike] = None,
    E: Optional[_ArrayLike] = None,
    stabilizing: bool = True,
    method: _Method = None,
) -> _Solution:
    """Solves the discrete algebraic Riccati equation.

    Finds the stabilizing solution X of
    ``A^T X A - E^T X E - (A^T X B + S) (R + B^T X B)^-1 (B^T X A + S^T) + Q = 0``
    (E the identity by default), as python-control's ``control.dare`` and
    SciPy's ``scipy.linalg.solve_discrete_are(a, b, q, r, e=e, s=s)`` do.
    Complex matrices give the Hermitian equation.

    Parameters
    ----------
    sys : object, optional
        In place of A and B: any object with ``.A`` and ``.B``.
    A : array_like
        State matrix of ``E x[k+1] = A x[k] + B u[k]``, shape (n, n); may be singular.
    B : array_like
        Input matrix, shape (n, m) (a 1-D array of length n is one column).
    Q : array_like
        State weight, symmetric (Hermitian), shape (n, n); it may be indefinite.
    R : array_like, optional
        Input weight, symmetric (Hermitian), shape (m, m); it may be singular
        as long as R + B^T X B is invertible. Default identity.
    S : array_like, optional
        Cross weight, shape (n, m). Default zero.
    E : array_like, optional
        Nonsingular descriptor matrix, shape (n, n). Default identity.
    stabilizing : bool, optional
        True (default) for the stabilizing solution, False for the
        anti-stabilizing one (closed-loop eigenvalues outside the unit circle).
    method : str, optional
        Accepted for python-control's signature; the DARE has one method.

    Returns
    -------
    X : numpy.ndarray
        Stabilizing solution, shape (n, n), symmetric (Hermitian).
    L : numpy.ndarray
        Closed-loop eigenvalues of A - B G (of the pencil (A - B G, E)),
        complex, shape (n,), inside the unit circle.
    G : numpy.ndarray
        Gain ``(R + B^T X B)^-1 (B^T X A + S^T)``, shape (m, n).

    Raises
    ------
    InvalidInputError
        Wrong shapes, non-finite entries, invalid weights or a singular E
        (also a ``ValueError``).
    SolverError
        No stabilizing solution (also a ``numpy.linalg.LinAlgError``).
    """
@overload
def dlqr(
    A: _ArrayLike,
    B: _ArrayLike,
    Q: _ArrayLike,
    R: Optional[_ArrayLike] = None,
    N: Optional[_ArrayLike] = None,
    *,
    integral_action: Optional[_ArrayLike] = None,
    method: _Method = None,
) -> tuple[_FloatArray, _FloatArray, _ComplexArray]:
    """Linear-quadratic regulator of a discrete-time system.

    Minimises ``sum(x[k]^T Q x[k] + u[k]^T R u[k] + 2 x[k]^T N u[k])`` for
    ``x[k+1] = A x[k] + B u[k]`` with ``u[k] = -K x[k]``, as python-control's
    ``control.dlqr(A, B, Q, R[, N])`` (or ``dlqr(sys, Q, R[, N])``) does, and
    returns the same tuple. A system object with ``dt = 0`` (continuous time)
    is refused.

    Parameters
    ----------
    sys : object, optional
        In place of A and B: any object with ``.A`` and ``.B``.
    A : array_like
        State matrix, shape (n, n).
    B : array_like
        Input matrix, shape (n, m).
    Q : array_like
        State weight, shape (n, n) (or (n + k, n + k) with k integrators).
    R : array_like, optional
        Input weight, shape (m, m). Default identity.
    N : array_like, optional
        Cross weight, shape (n, m) (or (n + k, m)). Default zero.
    integral_action : array_like, optional (keyword)
        C, shape (k, n): integrators z[k+1] = z[k] + C x[k] are added to the
        states, as in python-control.
    method : str, optional (keyword)
        Accepted for python-control's signature.

    Returns
    -------
    K : numpy.ndarray
        State-feedback gain, shape (m, n) (or (m, n + k)).
    S : numpy.ndarray
        Stabilizing solution of the Riccati equation.
    E : numpy.ndarray
        Closed-loop eigenvalues of A - B K, complex.

    Raises
    ------
    InvalidInputError
        Wrong shapes or invalid weights, or a continuous-time system object
        (also a ``ValueError``).
    SolverError
        No stabilizing solution (also a ``numpy.linalg.LinAlgError``).

    Warns
    -----
    UserWarning
        When the cost [[Q, N], [N^T, R]] is not positive semidefinite.
    """

@overload
def dlqr(
    sys: _System,
    /,
    Q: _ArrayLike,
    R: Optional[_ArrayLike] = None,
    N: Optional[_ArrayLike] = None,
    *,
    integral_action: Optional[_ArrayLike] = None,
    method: _Method = None,
) -> tuple[_FloatArray, _FloatArray, _ComplexArray]:
    """Linear-quadratic regulator of a discrete-time system.

    Minimises ``sum(x[k]^T Q x[k] + u[k]^T R u[k] + 2 x[k]^T N u[k])`` for
    ``x[k+1] = A x[k] + B u[k]`` with ``u[k] = -K x[k]``, as python-control's
    ``control.dlqr(A, B, Q, R[, N])`` (or ``dlqr(sys, Q, R[, N])``) does, and
    returns the same tuple. A system object with ``dt = 0`` (continuous time)
    is refused.

    Parameters
    ----------
    sys : object, optional
        In place of A and B: any object with ``.A`` and ``.B``.
    A : array_like
        State matrix, shape (n, n).
    B : array_like
        Input matrix, shape (n, m).
    Q : array_like
        State weight, shape (n, n) (or (n + k, n + k) with k integrators).
    R : array_like, optional
        Input weight, shape (m, m). Default identity.
    N : array_like, optional
        Cross weight, shape (n, m) (or (n + k, m)). Default zero.
    integral_action : array_like, optional (keyword)
        C, shape (k, n): integrators z[k+1] = z[k] + C x[k] are added to the
        states, as in python-control.
    method : str, optional (keyword)
        Accepted for python-control's signature.

    Returns
    -------
    K : numpy.ndarray
        State-feedback gain, shape (m, n) (or (m, n + k)).
    S : numpy.ndarray
        Stabilizing solution of the Riccati equation.
    E : numpy.ndarray
        Closed-loop eigenvalues of A - B K, complex.

    Raises
    ------
    InvalidInputError
        Wrong shapes or invalid weights, or a continuous-time system object
        (also a ``ValueError``).
    SolverError
        No stabilizing solution (also a ``numpy.linalg.LinAlgError``).

    Warns
    -----
    UserWarning
        When the cost [[Q, N], [N^T, R]] is not positive semidefinite.
    """
def lyap(
    A: _ArrayLike,
    Q: _ArrayLike,
    C: Optional[_ArrayLike] = None,
    E: Optional[_ArrayLike] = None,
    method: Optional[str] = None,
) -> _FloatArray:
    """Solves a continuous Lyapunov or Sylvester equation.

    ``lyap(A, Q)`` solves ``A X + X A^T + Q = 0``; ``lyap(A, Q, C)`` solves
    the Sylvester equation ``A X + X Q + C = 0``; ``lyap(A, Q, E=E)`` the
    generalized Lyapunov equation ``A X E^T + E X A^T + Q = 0``
    (python-control's ``lyap``).

    Parameters
    ----------
    A : array_like
        Shape (n, n).
    Q : array_like
        Shape (n, n) (Lyapunov) or (m, m) (Sylvester).
    C : array_like, optional
        Shape (n, m); selects the Sylvester equation.
    E : array_like, optional
        Nonsingular, shape (n, n); selects the generalized Lyapunov equation.
    method : str, optional
        Accepted for python-control's signature (``"slycot"``, ``"scipy"``,
        ``"auto"``): rispa solves by Bartels–Stewart.

    Returns
    -------
    X : numpy.ndarray
        Shape (n, n) or (n, m).

    Raises
    ------
    InvalidInputError
        Wrong shapes, non-finite entries, C and E together, a singular E.
    SolverError
        A singular equation (eigenvalues with λi(A) + λj(Q) ≈ 0).
    """

def dlyap(
    A: _ArrayLike,
    Q: _ArrayLike,
    C: Optional[_ArrayLike] = None,
    E: Optional[_ArrayLike] = None,
    method: Optional[str] = None,
) -> _FloatArray:
    """Solves a discrete Lyapunov (Stein) or Sylvester equation.

    ``dlyap(A, Q)`` solves ``A X A^T - X + Q = 0``; ``dlyap(A, Q, C)`` solves
    ``A X Q^T - X + C = 0``; ``dlyap(A, Q, E=E)`` the generalized Stein
    equation ``A X A^T - E X E^T + Q = 0`` (python-control's ``dlyap``).

    Parameters
    ----------
    A : array_like
        Shape (n, n).
    Q : array_like
        Shape (n, n) (Lyapunov) or (m, m) (Sylvester).
    C : array_like, optional
        Shape (n, m); selects the Sylvester equation.
    E : array_like, optional
        Nonsingular, shape (n, n); selects the generalized equation.
    method : str, optional
        Accepted for python-control's signature.

    Returns
    -------
    X : numpy.ndarray
        Shape (n, n) or (n, m).

    Raises
    ------
    InvalidInputError
        Wrong shapes, non-finite entries, C and E together, a singular E.
    SolverError
        A singular equation (eigenvalues with λi(A) λj(Q) ≈ 1).
    """

def max_spas_that_fit(
    occlusion: _Occlusion,
    tip_width_mm: Optional[float] = 5.8,
    lumen_radius_mm: Optional[float] = 25.0,
) -> int:
    """How many SPAs fit side by side at an occlusion.

    At occlusion ε the tips lie on a circle of diameter Dc = 2 R0 (1 - ε);
    each tip is a chord of width w, so n_max = floor(pi / asin(w / Dc)).

    Parameters
    ----------
    occlusion : float or str
        Occlusion ratio in 0..1 (or text such as ``"80%"``).
    tip_width_mm : float, optional
        Effective tip width of a bellows (mm). Default 5.8, which makes five
        SPAs the most that fit at 80 %, as the paper found.
    lumen_radius_mm : float, optional
        Relaxed lumen radius R0 (mm). Default 25.

    Returns
    -------
    int

    Raises
    ------
    InvalidInputError
        An occlusion outside 0..1 or a length that is not positive.

    Examples
    --------
    >>> import rispa
    >>> rispa.max_spas_that_fit(0.8, tip_width_mm=5.8)
    5
    """
@final
class GenerateOptions:
    """The options the four ``generate_*`` functions share, checked once, reusable across calls.

    Holds the keyword arguments that the four ``generate_*`` functions
    share, checked when it is made, so one set of options can be reused
    across calls: ``generate_symmetric(0.8, options=opts)``. Keywords given
    to the call as well replace the matching option, as
    :meth:`GenerateOptions.replace` does.

    Parameters
    ----------
    spas, duration_secs, rate_hz, params, seed, initial_occlusion, max_step_secs, integrator, allow_overlap, controller, horizon_secs, terminal_weight, calibration
        As for :func:`generate_symmetric` (units in the names: s, Hz); each
        is keyword-only and None (or left out) takes the default.

    Raises
    ------
    InvalidInputError
        A value out of range or of the wrong kind (the message names it).
    TypeError
        A keyword that is not an option, or ``allow_overlap`` not a bool.

    Examples
    --------
    >>> import rispa
    >>> opts = rispa.GenerateOptions(spas=4, duration_secs=1.0)
    >>> opts
    GenerateOptions(spas=4, duration_secs=1.0)
    >>> rispa.generate_symmetric(0.8, options=opts).occlusion.shape
    (21, 4)
    >>> opts.replace(seed=3).to_dict()
    {'spas': 4, 'duration_secs': 1.0, 'seed': 3}
    """

    def __new__(
        cls,
        *,
        spas: Optional[int] = None,
        duration_secs: Optional[float] = None,
        rate_hz: Optional[float] = 20.0,
        params: _Params = None,
        seed: _Seed = 0,
        initial_occlusion: Union[None, _Occlusion, Sequence[_Occlusion]] = None,
        max_step_secs: Optional[float] = None,
        integrator: Optional[str] = "auto",
        allow_overlap: bool = False,
        controller: Optional[str] = "lqr",
        horizon_secs: Optional[float] = None,
        terminal_weight: Optional[float] = None,
        calibration: Optional[_Path] = None,
    ) -> GenerateOptions:
        """The options the four ``generate_*`` functions share, checked once, reusable across calls.

        Holds the keyword arguments that the four ``generate_*`` functions
        share, checked when it is made, so one set of options can be reused
        across calls: ``generate_symmetric(0.8, options=opts)``. Keywords given
        to the call as well replace the matching option, as
        :meth:`GenerateOptions.replace` does.

        Parameters
        ----------
        spas, duration_secs, rate_hz, params, seed, initial_occlusion, max_step_secs, integrator, allow_overlap, controller, horizon_secs, terminal_weight, calibration
            As for :func:`generate_symmetric` (units in the names: s, Hz); each
            is keyword-only and None (or left out) takes the default.

        Raises
        ------
        InvalidInputError
            A value out of range or of the wrong kind (the message names it).
        TypeError
            A keyword that is not an option, or ``allow_overlap`` not a bool.

        Examples
        --------
        >>> import rispa
        >>> opts = rispa.GenerateOptions(spas=4, duration_secs=1.0)
        >>> opts
        GenerateOptions(spas=4, duration_secs=1.0)
        >>> rispa.generate_symmetric(0.8, options=opts).occlusion.shape
        (21, 4)
        >>> opts.replace(seed=3).to_dict()
        {'spas': 4, 'duration_secs': 1.0, 'seed': 3}
        """
    def replace(
        self,
        *,
        spas: Optional[int] = None,
        duration_secs: Optional[float] = None,
        rate_hz: Optional[float] = None,
        params: _Params = None,
        seed: _Seed = None,
        initial_occlusion: Union[None, _Occlusion, Sequence[_Occlusion]] = None,
        max_step_secs: Optional[float] = None,
        integrator: Optional[str] = None,
        allow_overlap: Optional[bool] = None,
        controller: Optional[str] = None,
        horizon_secs: Optional[float] = None,
        terminal_weight: Optional[float] = None,
        calibration: Optional[_Path] = None,
    ) -> GenerateOptions:
        """A copy with the options given here replaced (None restores a default).

        Returns
        -------
        GenerateOptions

        Raises
        ------
        InvalidInputError, TypeError
            As :class:`GenerateOptions` does.
        """
    def to_dict(self) -> dict[str, Any]:
        """The options given, as keyword arguments (defaults left out).

        Returns
        -------
        dict
        """
    # Options compare by their keywords; like a dict they are not hashable.
    __hash__: ClassVar[None]  # type: ignore[assignment]
    def __eq__(self, value: object, /) -> bool:
        """Return self==value."""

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
    integrator: Optional[str] = "auto",
    allow_overlap: bool = False,
    controller: Optional[str] = "lqr",
    horizon_secs: Optional[float] = None,
    terminal_weight: Optional[float] = None,
    calibration: Optional[_Path] = None,
    options: Union[None, GenerateOptions, Mapping[str, Any]] = None,
) -> Trajectory:
    """Simulates every SPA stepping to one occlusion at t = 0 under the ring's LQR.

    The ring starts fully retracted (at rest under the lowest valve pressure,
    about 12 % occlusion) unless ``initial_occlusion`` says otherwise. The
    controller runs at ``rate_hz``: it applies feed-forward plus LQR pressure,
    clamped to the valve range (every clamp is an event), and holds it until
    the next sample; RK4 integrates the plant between samples.

    Parameters
    ----------
    occlusion : float or str
        Target occlusion ratio in 0..1 (text such as ``"80%"`` works too).
    spas : int, optional
        Number of SPAs; default 5 (or the count ``params`` fixes).
    duration_secs : float, optional
        Length (s); default 10.
    rate_hz : float, optional
        Output and control rate (Hz); default 20.
    params : dict, str, os.PathLike or Ring, optional
        Parameters, as for :class:`Ring`.
    seed : int, optional
        Seed of the fabrication spread; default 0.
    initial_occlusion : float or sequence of float, optional
        Starting occlusion (at rest), one for all SPAs or one per SPA.
    max_step_secs : float, optional
        Largest RK4 step (s); default chosen from the stability limit.
    integrator : {"auto", "exact", "rk4"}, optional
        How the plant advances between samples: ``"exact"`` (its
        zero-order-hold discretisation), ``"rk4"`` (sub-steps under
        ``max_step_secs``), or ``"auto"`` (default: exact for the linear
        model, RK4 with a calibration).
    allow_overlap : bool, optional
        Accept targets at which neighbouring tips overlap (both deeper than
        the largest occlusion at which the ring's tips fit side by side, the
        chord criterion of ``rispa design``); refused by default.
    controller : {"lqr", "finite-horizon", "sdre"}, optional
        The feedback law: the static LQR (default); finite-horizon LQR over
        ``horizon_secs`` (default 2) with terminal cost ``terminal_weight``
        (default 100) times Q, then the LQR; or the SDRE, a Riccati solve per
        tick on the calibrated map (needs ``calibration``; a failed solve
        falls back to the LQR gain and is logged as a ``fallback`` event).
    horizon_secs, terminal_weight : float, optional
        The finite-horizon controller's options (refused with another one).
    calibration : str or os.PathLike, optional
        A calibration written by :func:`calibrate`: its per-SPA pressure →
        occlusion maps replace the linear static map in the feed-forward and
        the simulated plant; attached to the file.
    options : GenerateOptions or dict, optional
        The options above in one object, to reuse across calls; a keyword
        given as well replaces the option of that name.

    Returns
    -------
    Trajectory

    Raises
    ------
    InvalidInputError
        An occlusion outside 0..1 or not a number, a target the valves cannot
        hold, ``spas`` below 1, a bad parameter (all name the argument).
    TypeError
        A keyword that is not an option, ``allow_overlap`` not a bool, or
        ``options`` neither a GenerateOptions nor a dict.
    SolverError
        The LQR design or the simulation failed.

    Examples
    --------
    >>> import rispa
    >>> run = rispa.generate_symmetric(0.8)
    >>> bool(abs(run.occlusion[-1, 0] - 0.8) < 0.005)
    True
    """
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
    integrator: Optional[str] = "auto",
    allow_overlap: bool = False,
    controller: Optional[str] = "lqr",
    horizon_secs: Optional[float] = None,
    terminal_weight: Optional[float] = None,
    calibration: Optional[_Path] = None,
    options: Union[None, GenerateOptions, Mapping[str, Any]] = None,
) -> Trajectory:
    """Simulates each SPA stepping to its own occlusion at t = 0.

    The paper's full closure is ``generate_asymmetric([1.0, 0.8, 0.8, 0.8, 0.8])``:
    SPA 0 reaches the centre while the others hold 80 %.

    Parameters
    ----------
    occlusions : sequence of float or str
        One target occlusion ratio (0..1) per SPA, or one comma-separated
        text such as ``"1.0,0.8,0.8,0.8,0.8"`` (percentages work too).
    spas : int, optional
        Number of SPAs; default ``len(occlusions)``.
    duration_secs, rate_hz, params, seed, initial_occlusion, max_step_secs, integrator, allow_overlap, controller, horizon_secs, terminal_weight, calibration, options
        As for :func:`generate_symmetric`.

    Returns
    -------
    Trajectory

    Raises
    ------
    InvalidInputError
        An occlusion outside 0..1, a count that does not match ``spas``, a
        target the valves cannot hold.
    SolverError
        The LQR design or the simulation failed.
    """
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
    integrator: Optional[str] = "auto",
    allow_overlap: bool = False,
    controller: Optional[str] = "lqr",
    horizon_secs: Optional[float] = None,
    terminal_weight: Optional[float] = None,
    calibration: Optional[_Path] = None,
    options: Union[None, GenerateOptions, Mapping[str, Any]] = None,
) -> Trajectory:
    """Simulates the peristaltic wave: every SPA follows a raised cosine.

    The reference is ``baseline + (amplitude - baseline) (1 - cos(2 pi f t)) / 2``
    with ``f = frequency_cpm / 60``: from the trough ``baseline`` up to the
    peak ``amplitude`` and back, ``cycles`` times. The ring starts at rest on
    the trough.

    Parameters
    ----------
    amplitude : float or str
        Peak occlusion ratio (0..1), as the paper names its waves.
    frequency_cpm : float, optional
        Wave frequency (cycles/min); default 3, the stomach's.
    cycles : float, optional
        Number of cycles; default 1.
    baseline : float or str, optional
        Trough occlusion ratio; default 0.2 (just above what the vacuum holds).
    spas, duration_secs, rate_hz, params, seed, initial_occlusion, max_step_secs, integrator, allow_overlap, controller, horizon_secs, terminal_weight, calibration, options
        As for :func:`generate_symmetric`; the default duration is
        ``cycles * 60 / frequency_cpm`` seconds.

    Returns
    -------
    Trajectory

    Raises
    ------
    InvalidInputError
        An amplitude or baseline outside 0..1, a baseline above the
        amplitude, a frequency outside (0, 600] cycles/min, cycles not positive.
    SolverError
        The LQR design or the simulation failed.
    """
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
    integrator: Optional[str] = "auto",
    allow_overlap: bool = False,
    controller: Optional[str] = "lqr",
    horizon_secs: Optional[float] = None,
    terminal_weight: Optional[float] = None,
    calibration: Optional[_Path] = None,
    options: Union[None, GenerateOptions, Mapping[str, Any]] = None,
) -> Trajectory:
    """Simulates piecewise-linear targets: row k of ``occlusions`` at ``times_secs[k]``.

    Between rows the reference moves linearly; after the last row it holds.
    The ring starts at rest on the first row.

    Parameters
    ----------
    times_secs : array_like
        Strictly increasing times (s) from 0, shape (k,).
    occlusions : array_like
        Target occlusion ratio per SPA at each time, shape (k, n).
    spas, duration_secs, rate_hz, params, seed, initial_occlusion, max_step_secs, integrator, allow_overlap, controller, horizon_secs, terminal_weight, calibration, options
        As for :func:`generate_symmetric`; the default ``spas`` is n and the
        default duration the last time (10 s for a single row).

    Returns
    -------
    Trajectory

    Raises
    ------
    InvalidInputError
        Shapes that do not match, times that do not increase, an occlusion
        outside 0..1 or one the valves cannot hold.
    SolverError
        The LQR design or the simulation failed.

    See Also
    --------
    read_targets : reads such a table from a CSV file.
    """
def read_targets(path: _Path) -> tuple[_FloatArray, _FloatArray]:
    """Reads a custom target table from a CSV file.

    Rows are ``time_secs, occlusion of SPA 0, SPA 1, ...`` (ratios or
    percentages such as ``80%``); a first row that is not numeric is a
    header; blank lines and ``#`` comments are skipped.

    Parameters
    ----------
    path : str or os.PathLike
        The CSV file.

    Returns
    -------
    times_secs : numpy.ndarray
        Shape (k,) (s).
    occlusions : numpy.ndarray
        Shape (k, n), occlusion ratios.

    Raises
    ------
    MissingFileError
        The file does not exist.
    InvalidInputError
        A malformed row (the message names the line and column).
    """
def recover(broken_path: Union[str, os.PathLike[str]], output_path: Union[str, os.PathLike[str]]) -> dict[str, Any]:
    """Restores a recording cut short (as ``rispa recover``).

    A run killed by SIGKILL or a power loss leaves ``NAME.mcap.partial``
    (or a file without its end); every chunk it flushed (at least one per
    second of recording) is still there. This reads it record by record up
    to the first cut or damaged one and writes what it found as a new,
    finished file that :func:`read` opens.

    Parameters
    ----------
    broken_path : str or os.PathLike
        The cut recording.
    output_path : str or os.PathLike
        The file to write (refused if it is a directory, a device or locked
        by another writer; nothing is left behind on failure).

    Returns
    -------
    dict
        ``path``, ``messages``, ``metadata`` and ``attachments`` restored,
        ``last_log_time_ns`` (what came after it is lost), ``was_complete``
        (the file had its footer), ``stopped_because`` (why reading stopped,
        or None); what ``rispa recover --json`` prints.

    Raises
    ------
    MissingFileError
        ``broken_path`` does not exist.
    InvalidFileError
        It holds not even the MCAP start, or no message.
    """

def read(source: Union[_Path, bytes, bytearray, memoryview, BinaryIO]) -> Recording:
    """Reads a rispa trajectory file (MCAP).

    Parameters
    ----------
    source : str, os.PathLike, bytes or binary file object
        The file: its path, its bytes, or an open binary file (anything with ``read``).

    Returns
    -------
    Recording
        Numpy arrays per topic, one row per message, plus metadata,
        attachments and message counts.

    Raises
    ------
    MissingFileError
        The file does not exist (also ``FileNotFoundError`` and ``ValueError``).
    FileError
        The file cannot be read.
    InvalidFileError
        Not an MCAP file, not a rispa trajectory, truncated or corrupt (also
        ``ValueError``).

    Examples
    --------
    >>> import rispa, tempfile, os
    >>> path = os.path.join(tempfile.mkdtemp(), "sym80.mcap")
    >>> _ = rispa.generate_symmetric(0.8, duration_secs=1).write(path)
    >>> rispa.read(path).state["occlusion"].shape
    (21, 5)
    >>> rispa.read(open(path, "rb").read()).state["occlusion"].shape
    (21, 5)
    """
def write(
    path: Union[_Path, BinaryIO],
    trajectory: Trajectory,
    *,
    start_time_ns: Optional[int] = None,
    metadata: Optional[Mapping[str, Any]] = None,
    attachments: Optional[Sequence[tuple[str, str, Union[bytes, str]]]] = None,
) -> Optional[pathlib.Path]:
    """Writes a :class:`Trajectory` to an MCAP file (same as ``trajectory.write(path, ...)``).

    Parameters
    ----------
    path : str, os.PathLike or binary file object
        Output file; its directory must exist.
    trajectory : Trajectory
        What to write.
    start_time_ns : int, optional
        Time of the first sample (ns since the Unix epoch). Default: now.
    metadata : dict, optional
        Extra entries of the ``rispa`` metadata record.
    attachments : list of (str, str, bytes), optional
        Extra files to attach: name, media type, content.

    Returns
    -------
    pathlib.Path or None
        The file written (None for a file object).
    """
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
) -> Optional[pathlib.Path]:
    """Writes a trajectory given as arrays to an MCAP file.

    Equivalent to ``Trajectory.from_arrays(...).write(path, ...)``; see
    :meth:`Trajectory.from_arrays` for the arrays and their defaults (with
    neither ``occlusion`` nor ``displacement_mm`` the state is the model's
    open-loop response to ``pressure_kpa``).

    Parameters
    ----------
    path : str or os.PathLike
        Output file; its directory must exist.
    time_secs : array_like
        Sample times (s), shape (N,), strictly increasing, from 0 or later.
    reference_occlusion : array_like
        Desired occlusion ratio per SPA, shape (N, n).
    pressure_kpa : array_like
        Pressure command per SPA (kPa), shape (N, n), inside the valve range.
    occlusion, displacement_mm, velocity_mm_s, reference_displacement_mm, clamped, events, rate_hz, params, seed
        As for :meth:`Trajectory.from_arrays`.
    start_time_ns, metadata, attachments
        As for :meth:`Trajectory.write`.

    Returns
    -------
    pathlib.Path
        The file written.

    Raises
    ------
    InvalidInputError
        A shape that does not match or a value out of range (named); no file is written.
    MissingFileError
        The directory does not exist.
    """

@final
class MockRig:
    """A simulated ring of SPAs (seeded plant, sensors with noise, faults on demand).

    The object holds the configuration; every :func:`replay` or
    :func:`calibrate` starts a fresh rig from it (vented, at rest), so runs
    with the same rig and seed are reproducible.

    Parameters
    ----------
    spas : int
        Number of SPAs (1 … 10000). Default 5.
    seed : int
        Seed of the spread between SPAs and of the sensor noise (≥ 0).
    faults : list of str, optional
        Faults to switch on, each ``KIND:CHANNEL@SECS`` with KIND one of
        ``sensor-dropout``, ``stuck-valve``, ``leak`` (simulated time).
    config : str, os.PathLike or dict, optional
        The twin: a TOML file (``rispa rig template mock`` prints every key
        with its default, unit and source) or a dict of the same shape, e.g.
        ``{"plant": {"stiffness_scale": 1.3}}``. Default: the documented twin.

    Raises
    ------
    InvalidInputError
        For a bad count, seed or fault.
    """
    def __new__(
        cls,
        spas: int = 5,
        seed: int = 0,
        faults: Optional[Sequence[str]] = None,
        config: Union[_Path, dict[str, Any], None] = None,
    ) -> MockRig:
        """A simulated ring of SPAs (seeded plant, sensors with noise, faults on demand).

        The object holds the configuration; every :func:`replay` or
        :func:`calibrate` starts a fresh rig from it (vented, at rest), so runs
        with the same rig and seed are reproducible.

        Parameters
        ----------
        spas : int
            Number of SPAs (1 … 10000). Default 5.
        seed : int
            Seed of the spread between SPAs and of the sensor noise (≥ 0).
        faults : list of str, optional
            Faults to switch on, each ``KIND:CHANNEL@SECS`` with KIND one of
            ``sensor-dropout``, ``stuck-valve``, ``leak`` (simulated time).
        config : str, os.PathLike or dict, optional
            The twin: a TOML file (``rispa rig template mock`` prints every key
            with its default, unit and source) or a dict of the same shape, e.g.
            ``{"plant": {"stiffness_scale": 1.3}}``. Default: the documented twin.

        Raises
        ------
        InvalidInputError
            For a bad count, seed or fault.
        """
    @property
    def spas(self) -> int:
        """Number of SPAs."""
    @property
    def seed(self) -> int:
        """The seed."""
    @property
    def faults(self) -> list[str]:
        """The scheduled faults, as ``KIND:CHANNEL@SECS`` strings."""
    @property
    def config(self) -> dict[str, Any]:
        """The twin's configuration as a dict (the TOML's shape, SI units)."""

def replay(
    trajectory_path: _Path,
    output_path: _Path,
    *,
    rig: Optional[MockRig] = None,
    repeats: int = 1,
    closed_loop: bool = False,
    calibration: Optional[_Path] = None,
    speed: Union[str, float, None] = None,
    seed: int = 0,
    controller: Optional[str] = None,
    horizon_secs: Optional[float] = None,
    terminal_weight: Optional[float] = None,
) -> dict[str, Any]:
    """Replays a trajectory on the mock rig, repeated, and records it as MCAP.

    Parameters
    ----------
    trajectory_path : str or os.PathLike
        A trajectory made by ``rispa.generate_*(...).write(path)``.
    output_path : str or os.PathLike
        The recording to write (its directory must exist).
    rig : MockRig, optional
        The rig; default ``MockRig(spas=<the trajectory's>, seed=seed)``.
    repeats : int
        Passes through the trajectory (≥ 1).
    closed_loop : bool
        Track the reference from the sensors (needs ``calibration``).
    calibration : str or os.PathLike, optional
        A calibration written by :func:`calibrate`.
    speed : "max"
        As fast as possible; real time (1) is refused from Python.
    seed : int
        Seed of the default rig (ignored when ``rig`` is given).
    controller : {"lqr", "finite-horizon", "sdre"}, optional
        Closed loop only: the discrete LQR with integral action (default),
        finite-horizon LQR from each repeat's start over ``horizon_secs``
        (default 2) with terminal cost ``terminal_weight`` (default 100) times
        Q, or the SDRE on the calibration's maps (a DARE per SPA and tick; a
        failed solve uses the LQR gain and is logged as a ``fallback`` event).
    horizon_secs, terminal_weight : float, optional
        The finite-horizon controller's options.

    Returns
    -------
    ReplayResult
        ``status`` ("completed", "interrupted" or "faulted"), ``signal`` (the
        signal that stopped it, or None), ``fault`` (the fault that stopped
        it, or None), ``path``, ``repeats_completed``, ``ticks``,
        ``plan_ticks`` (ticks per pass), ``rate_hz``, ``jitter`` (ticks,
        mean_secs, p99_secs, max_secs, overruns), ``faults`` (every fault or
        dropout logged), ``clamped_ticks`` and ``median_abs_error``;
        ``to_dict()`` gives the JSON form.

    Raises
    ------
    InvalidInputError
        Before anything is written: a trajectory for another number of SPAs, a
        bad option, closed loop without calibration, a calibration of another rig.
    MissingFileError
        A trajectory or calibration that does not exist.
    """
def calibrate(
    output_path: _Path,
    *,
    rig: Optional[MockRig] = None,
    seed: int = 0,
    speed: Union[str, float, None] = None,
    direction: str = "up",
) -> dict[str, Any]:
    """Runs the paper's calibration staircase on the mock rig and writes the fits.

    Parameters
    ----------
    output_path : str or os.PathLike
        The calibration JSON to write; the staircase recording goes next to it
        (see ``staircase_path`` in the result).
    rig : MockRig, optional
        The rig; default ``MockRig(seed=seed)`` (5 SPAs).
    seed : int
        Seed of the default rig (ignored when ``rig`` is given).
    speed : "max"
        As fast as possible; real time (1) is refused from Python.
    direction : "up", "down" or "both"
        Which way the staircase runs: up from −80 kPa (the paper's), down
        from 140 kPa (the branch trajectories approach their holds on), or up
        and down again (the map through the middle of the hysteresis, its
        width as each SPA's ``hysteresis_occlusion``).

    Returns
    -------
    CalibrationResult
        The calibration: ``spas`` (per SPA the pressure → occlusion map points
        ``pressure_kpa``/``occlusion``, ``rms_residual``, ``interpolation_rms``,
        ``occlusion_range``), ``sensors`` (per sensor the model and its
        residuals), ``points``, ``rig`` …; plus ``path`` and ``staircase_path``.
        ``to_dict()`` gives the file's JSON form with those two keys.
    """
def analyze(recording_path: _Path) -> dict[str, Any]:
    """The paper's table of a rig recording (as ``rispa analyze --json``).

    Parameters
    ----------
    recording_path : str or os.PathLike
        A recording written by :func:`replay`.

    Returns
    -------
    AnalysisResult
        ``rows`` (one :class:`SpaRow` per measured SPA: ``spa``, ``target``,
        ``measured`` and ``truth`` with ``final_median``, ``final_std``,
        ``error``, ``settling_time_secs`` …, ``hold_pressure_kpa``,
        ``nonlinear``), ``dropped_out_spas`` (SPAs without a valid
        measurement, left out of the summary), ``summary_spas`` (how many
        SPAs the medians over SPAs are taken over), ``repeats``, ``n_spas``,
        ``median_abs_error``, ``max_abs_error`` …; ``to_dict()`` is what
        ``rispa analyze --json`` prints.
    """

def identify(
    recordings: Sequence[_Path],
    output_path: Optional[_Path] = None,
    *,
    input: str = "command",
    plateau_secs: float = 4.0,
    linear_min_kpa: float = -10.0,
) -> dict[str, Any]:
    """Identifies the model's parameters from rig recordings (as ``rispa identify``).

    From a calibration staircase and any replay recordings (commands in,
    the sensors' calibrated occlusion out) it fits per SPA the static map
    (linear, and the calibrated nonlinear one), the time constant and the
    valve lag, each with its standard error, and the prediction fit (NRMSE,
    as MATLAB's ``compare``) on the repeats held out of the fit.

    Parameters
    ----------
    recordings : sequence of str or os.PathLike
        Recordings of one rig (``rispa.calibrate``'s staircase, ``rispa.replay``'s output).
    output_path : str or os.PathLike, optional
        Where to write the parameter file (the ``params`` TOML that
        ``generate_*(params=...)`` and ``rispa generate --params`` take).
    input : "command" or "feedback"
        What drives the model: the command (through the identified valve
        lag) or the valve's measured pressure.
    plateau_secs : float
        A command held at least this long is a point of the static map (s).
    linear_min_kpa : float
        The linear map is fitted to plateaus at or above this pressure (kPa).

    Returns
    -------
    IdentifyResult
        ``spas`` (per SPA ``static_gain_per_kpa``, ``rest_occlusion``,
        ``time_constant_secs``, ``valve_time_constant_secs`` as value and
        standard error, ``nonlinear_map``, ``fit_percent`` …), ``fixed``
        (what the data cannot give, and why), ``params`` (the file's content),
        ``warnings`` (a poor linear map, a model that predicts worse than the
        default) and ``path``.

    Raises
    ------
    InvalidInputError
        Recordings without sensors or commands, of different SPA counts or
        rigs, one run given twice, a staircase too short to fit, bad options.
    MissingFileError
        A recording that does not exist.
    """


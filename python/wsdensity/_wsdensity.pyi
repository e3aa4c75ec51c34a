"""Type stubs of the native module ``wsdensity._wsdensity`` (re-exported by ``wsdensity``).

Exceptions, for every function and method below:

* ``ValueError`` — bad input, with the library's message naming the file, the field and the
  value (spec and series files, settings, grids, too many configurations to enumerate,
  operands on different spacings);
* ``MemoryError`` — the work would exceed ``memory_limit`` (MiB); refused before allocating;
* ``OSError`` (``FileNotFoundError``, ``PermissionError``, ...) — a file could not be read or
  written (``filename`` is set);
* ``KeyboardInterrupt`` — Ctrl-C during a long call: the work is cancelled, nothing is
  returned or written.
"""

from os import PathLike
from typing import Any, Literal, Optional, Union

import numpy as np
import numpy.typing as npt

__version__: str

_Path = Union[str, "PathLike[str]"]
_F64 = npt.NDArray[np.float64]
_Method = Literal["auto", "enumerate", "sample", "discrete", "hermite"]
_Kernel = Literal["bilinear", "moment-corrected", "moment_corrected"]
_Solver = Literal["beam", "exact", "greedy"]
_I64 = npt.NDArray[np.int64]
_Target = Union[tuple[float, float, float], tuple[float, float], "npt.ArrayLike"]

DEFAULT_MAX_CONFIGURATIONS: float

class Manipulator:
    """A discretely actuated manipulator: a chain of modules (base first) and the bin spacing
    of its workspace grid."""

    @staticmethod
    def from_file(path: _Path) -> "Manipulator":
        """Read and validate a spec file (TOML, the CLI's format)."""
    @staticmethod
    def from_toml(text: str, source: str = "<string>", base_dir: Optional[_Path] = None) -> "Manipulator":
        """Parse spec text; ``source`` names it in messages, ``base_dir`` resolves ``file`` keys."""
    @staticmethod
    def paper() -> "Manipulator":
        """The paper's Section 4 manipulator (8 trusses, 4^24 configurations): the CLI's default."""
    def with_grid(
        self, dx: Optional[float] = None, dy: Optional[float] = None, angles: Optional[int] = None
    ) -> "Manipulator":
        """The same manipulator on another bin spacing (``None`` keeps a value)."""
    @property
    def toml(self) -> str:
        """The spec's TOML text (with the grid set by ``with_grid``)."""
    @property
    def name(self) -> str:
        """The spec's name."""
    @property
    def source(self) -> str:
        """Where the spec came from."""
    @property
    def configurations(self) -> Union[int, float]:
        """Configuration count: an int when exact (below 2^128), else a float."""
    @property
    def log10_configurations(self) -> float:
        """``log10`` of the configuration count."""
    @property
    def spacing(self) -> dict[str, Any]:
        """``{"dx", "dy", "angles"}``."""
    @property
    def modules(self) -> list[dict[str, Any]]:
        """The chain's modules, base first: ``name``, ``kind``, ``states`` (array ``(k, 3)`` of
        ``(x, y, θ)``), and ``width``/``mirrored`` (trusses) or ``length`` (revolute links)."""
    def info(self) -> dict[str, Any]:
        """What ``wsdensity info`` reports: ``name``, ``source``, ``modules``, ``configurations``,
        ``log10_configurations``, ``grid``, ``bytes_per_array``, ``enumerable``, ``auto_method``,
        ``predicted_seconds``."""

class Density:
    """A workspace density on an SE(2) grid with its ``density.json`` metadata.

    ``values[i, j, k]`` is the density in the bin centred at ``(x[i], y[j], theta[k])``
    (frames per unit ``dx dy dθ``, times ``exp(log_factor)``)."""

    @property
    def values(self) -> _F64:
        """float64, shape ``(nx, ny, nθ)``, C order: the CLI's ``density.npy``. A read-only view
        of the result's memory (no copy)."""
    @property
    def x(self) -> _F64:
        """x bin centres ``(i0 + i)·dx``."""
    @property
    def y(self) -> _F64:
        """y bin centres ``(j0 + j)·dy``."""
    @property
    def theta(self) -> _F64:
        """Angle bin centres ``k·2π/nθ`` wrapped to ``[−π, π)`` (bin 0 is θ = 0)."""
    @property
    def grid(self) -> dict[str, Any]:
        """``density.json``'s ``grid``: ``i0, nx, j0, ny, angles, dx, dy``."""
    @property
    def metadata(self) -> dict[str, Any]:
        """Everything ``density.json`` holds, with the same keys."""
    @property
    def error_estimate(self) -> dict[str, Any] | None:
        """The estimated error (``density.json``'s ``error_estimate``): ``xy`` and ``3d``
        (relative L1 fractions), ``how``, ``seconds``; zeros with ``how == "exact"`` for
        enumeration; ``None`` for results that carry none (products, evaluated series)."""
    @property
    def mass(self) -> float:
        """``∫ρ dμ``; the configuration count for exact results."""
    @property
    def log_factor(self) -> float:
        """Natural log of the factor multiplying ``values`` (0 unless ρ overflows f64)."""
    @property
    def method(self) -> str:
        """How it was computed (``density.json``'s ``method``)."""
    @property
    def configurations(self) -> Union[int, float]:
        """The configuration count recorded."""
    def xy_marginal(self) -> _F64:
        """``∫ values dθ``, shape ``(nx, ny)``."""
    def theta_marginal(self) -> _F64:
        """``∫∫ values dx dy``, length ``nθ``."""
    def relative_l1(self, reference: "Density", xy: bool = False) -> float:
        """``Σ|self − ref| / Σ|ref|`` over both grids (3-D, or the xy-marginals), as ``wsdensity diff``."""
    def save(self, dir: _Path) -> None:
        """Write ``density.npy``, ``density.json``, ``xy.png``, ``theta.png`` into ``dir``, all or nothing."""
    def _repr_png_(self) -> bytes:
        """The xy-marginal as a PNG (the CLI's ``xy.png``); Jupyter shows it."""

class Series:
    """A Hermite–Fourier series ``ρ = e^λ Σ h_i(x/L) h_j(y/L) [a_ijk cos kθ + b_ijk sin kθ]``."""

    @property
    def a(self) -> _F64:
        """Cosine coefficients, shape ``(nx, ny, nk)``, read-only view."""
    @property
    def b(self) -> _F64:
        """Sine coefficients (``b[:, :, 0] == 0``), read-only view."""
    @property
    def scale(self) -> float:
        """The scale ``L``."""
    @property
    def log_factor(self) -> float:
        """The log factor ``λ``."""
    @property
    def sizes(self) -> tuple[int, int, int]:
        """Terms per axis ``(nx, ny, nk)``."""
    @property
    def mass(self) -> float:
        """``∫ρ dμ``."""
    @property
    def log_mass(self) -> float:
        """``ln ∫ρ dμ``."""
    @property
    def provenance(self) -> dict[str, Any]:
        """Where it came from (the series file's ``provenance``)."""
    def value(self, x: float, y: float, theta: float) -> float:
        """``ρ(x, y, θ)``."""
    def convolve(self, other: "Series", truncate: Optional[int] = None) -> "Series":
        """Closed-form ``self * other`` (``self`` base side), truncated to ``truncate`` terms per axis."""
    def power(self, b: int, truncate: Optional[int] = None) -> "Series":
        """``b``-fold convolution power by binary powers."""
    def evaluate(
        self, like: Optional[Density] = None, *, dx: float = 0.05, angles: int = 50, memory_limit: int = 4096
    ) -> Density:
        """Bin averages on ``like``'s grid, or on the CLI's default grid around the origin."""
    def save(self, path: _Path) -> None:
        """Write the series file (JSON) atomically."""
    @staticmethod
    def load(path: _Path) -> "Series":
        """Read and validate a series file."""

def workspace(
    m: Manipulator,
    method: _Method = "auto",
    *,
    samples: int = 100_000_000,
    seed: int = 1,
    segment: Optional[int] = None,
    refine: Optional[int] = None,
    refine_theta: Optional[int] = None,
    time_budget: float = 1.0,
    kernel: _Kernel = "moment-corrected",
    order: int = 60,
    scale: Union[float, Literal["auto"], None] = "auto",
    truncate: Optional[int] = None,
    truncation: Literal["project", "plain"] = "project",
    exact_frames: bool = False,
    max_configurations: float = ...,
    memory_limit: int = 4096,
) -> Density:
    """The workspace density of ``m`` (``wsdensity workspace``; settings as its flags).

    ``auto`` (and ``discrete`` without ``refine``/``refine_theta``) takes the most accurate
    setting the cost model predicts to finish within ``time_budget`` seconds
    (``m.info()["auto_method"]`` says which, ``m.info()["predicted_seconds"]`` lists the
    predictions). Releases the GIL."""

def enumerate(m: Manipulator, *, max_configurations: float = ..., memory_limit: int = 4096) -> Density:
    """Exact histogram of every configuration (``wsdensity enumerate``)."""

def sample(m: Manipulator, samples: int = 100_000_000, seed: int = 1, *, memory_limit: int = 4096) -> Density:
    """Seeded Monte Carlo histogram scaled to the configuration count (``wsdensity sample``)."""

def load(path: _Path) -> Density:
    """Read a result directory (or its ``density.json``/``density.npy``)."""

def convolve(a: Density, b: Density, *, kernel: _Kernel = "bilinear", memory_limit: int = 4096) -> Density:
    """Discrete SE(2) convolution ``a * b`` (``a`` base side) of densities on one spacing."""

def power(a: Density, times: int, *, kernel: _Kernel = "bilinear", memory_limit: int = 4096) -> Density:
    """``a`` convolved with itself ``times`` times, by binary powers."""

def fit(
    m: Manipulator, order: int = 10, scale: Union[float, Literal["auto"], None] = "auto", *, max_configurations: float = ...
) -> Series:
    """Exact Hermite–Fourier fit of every end frame of ``m`` (``wsdensity fit``)."""

class Solution:
    """One solved IK target."""

    @property
    def states(self) -> list[int]:
        """One state index per module, base first."""
    @property
    def reached(self) -> tuple[float, float, float]:
        """The end frame ``(x, y, theta)`` the states reach (theta in ``[−π, π)``)."""
    @property
    def distance(self) -> float:
        """``d = sqrt(position_error² + (ℓ·angle_error)²)``."""
    @property
    def position_error(self) -> float:
        """``|p_reached − p_target|``."""
    @property
    def angle_error(self) -> float:
        """``|Δθ|`` in radians (0 for position-only queries)."""
    @property
    def outside(self) -> bool:
        """The target's position lies outside the chain's exact position hull."""

class Solutions:
    """Solved targets, one row each, as read-only numpy views (no copies); ``len()`` and
    ``[i]`` (a ``Solution``) work too."""

    @property
    def states(self) -> _I64:
        """int64, shape ``(n, modules)``."""
    @property
    def reached(self) -> _F64:
        """float64, shape ``(n, 3)``: ``(x, y, theta)`` per target."""
    @property
    def distance(self) -> _F64:
        """``d`` per target, shape ``(n,)``."""
    @property
    def position_error(self) -> _F64:
        """Position error per target, shape ``(n,)``."""
    @property
    def angle_error(self) -> _F64:
        """Angle error per target, shape ``(n,)``."""
    @property
    def outside(self) -> npt.NDArray[np.bool_]:
        """Targets outside the chain's exact position hull, shape ``(n,)``."""
    @property
    def changes(self) -> Optional[_I64]:
        """``solve_path`` only: module states changed from the previous solution."""
    def __len__(self) -> int: ...
    def __getitem__(self, i: int) -> Solution: ...

class IkPlan:
    """An inverse-kinematics plan of a manipulator (``wsdensity ik-plan``): built once, then
    each query takes milliseconds. Distances are ``d = sqrt(|Δp|² + (ℓ·Δθ)²)``."""

    def __init__(
        self,
        m: Manipulator,
        *,
        angle_weight: Optional[float] = None,
        exact_tail: Optional[int] = None,
        memory_limit: int = 4096,
        max_tail_frames: int = 2**24,
    ) -> None: ...
    @staticmethod
    def load(path: _Path, m: Manipulator, *, memory_limit: int = 4096) -> "IkPlan":
        """Read a plan written by ``IkPlan.save`` or ``wsdensity ik-plan`` for ``m``."""
    def save(self, path: _Path) -> None:
        """Write the plan directory (``plan.json``, ``fields.f32``) that ``wsdensity ik --plan`` reads."""
    @property
    def angle_weight(self) -> float:
        """``ℓ``, a length per radian."""
    @property
    def exact_tail(self) -> int:
        """Modules solved exactly against the k-d tree."""
    @property
    def modules(self) -> int:
        """Modules in the chain."""
    @property
    def fingerprint(self) -> str:
        """The chain's fingerprint (16 hex digits), as ``plan.json`` records it."""
    @property
    def build_seconds(self) -> float:
        """Seconds the build (or load) took."""
    def solve(
        self,
        target: _Target,
        solver: _Solver = "beam",
        *,
        beam: int = 32,
        position_only: bool = False,
        max_exact_queries: float = 4294967296.0,
    ) -> Solution:
        """Solve one target ``(x, y, theta)`` (``(x, y)`` with ``position_only``), as ``wsdensity ik --target``."""
    def solve_many(
        self,
        targets: "npt.ArrayLike",
        solver: _Solver = "beam",
        *,
        beam: int = 32,
        position_only: bool = False,
        max_exact_queries: float = 4294967296.0,
    ) -> Solutions:
        """Solve every row of an ``(n, 3)`` array in parallel, as ``wsdensity ik --targets``."""
    def solve_path(
        self,
        targets: "npt.ArrayLike",
        solver: _Solver = "beam",
        *,
        tolerance: float = 0.005,
        beam: int = 32,
        position_only: bool = False,
        max_exact_queries: float = 4294967296.0,
    ) -> Solutions:
        """Consecutive targets of a motion, preferring few state changes (``wsdensity ik --path``)."""

class Design:
    """The result of ``design``: parameters, start and best designs at the final settings, and
    every evaluation of the search."""

    @property
    def parameters(self) -> list[dict[str, Any]]:
        """``path``, ``lo``, ``hi``, ``integer``, ``domain``, ``start``, ``best`` per parameter."""
    @property
    def best_values(self) -> list[float]:
        """The best values found, in the order of ``parameters``."""
    @property
    def start_values(self) -> list[float]:
        """The spec's own values."""
    @property
    def best_objective(self) -> float:
        """The objective's figure for the best design at the final settings."""
    @property
    def start_objective(self) -> float:
        """The objective's figure for the start design at the final settings."""
    @property
    def maximises(self) -> bool:
        """True for region objectives (higher is better)."""
    @property
    def best(self) -> Manipulator:
        """The best design (the spec ``design.toml`` holds)."""
    @property
    def start(self) -> Manipulator:
        """The start design."""
    @property
    def density(self) -> Density:
        """The best design's density at the final settings."""
    @property
    def start_density(self) -> Density:
        """The start design's density at the final settings."""
    @property
    def evaluations(self) -> list[dict[str, Any]]:
        """Every evaluation: ``index``, ``run``, ``values``, ``score`` or ``infeasible``, ``seconds``."""
    @property
    def termination(self) -> str:
        """Why the search ended."""
    @property
    def json(self) -> dict[str, Any]:
        """Everything ``design.json`` holds."""
    def save(self, dir: _Path) -> None:
        """Write the CLI's result directory (``design.toml``, ``design.json``, density files,
        ``design.png``), all or nothing."""

def design(
    m: Manipulator,
    vary: Union[dict[str, tuple[float, float]], list[Union[str, tuple[str, float, float]]], str],
    objective: Literal["match", "region"] = "match",
    *,
    target: Union[Density, _Path, None] = None,
    absolute: bool = False,
    regions: Optional[list[Union[str, tuple[tuple[float, float], ...]]]] = None,
    frames: Union[_Path, "npt.ArrayLike", None] = None,
    aggregate: Literal["min", "mean"] = "min",
    require_reach: bool = False,
    evaluations: int = 300,
    time_limit: Optional[float] = None,
    seed: int = 1,
    sigma: float = 0.25,
    max_configurations: float = ...,
    memory_limit: int = 4096,
) -> Design:
    """Module parameters of ``m`` for a prescribed density (``wsdensity design``).

    ``vary`` names the fields that may change and their bounds (``{"vgt.legs.min": (0.1, 0.3)}``
    or ``["vgt.legs.min=0.1..0.3"]``). ``objective="match"`` minimises the relative L1
    distance to ``target`` (unit-mass shapes unless ``absolute``); ``"region"`` maximises the
    ``aggregate`` density over ``regions`` boxes (``"X0..X1,Y0..Y1[,T0..T1]"``) and/or
    ``frames``. CMA-ES with restarts; releases the GIL."""

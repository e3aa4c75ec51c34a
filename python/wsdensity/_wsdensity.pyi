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
        ``log10_configurations``, ``grid``, ``bytes_per_array``, ``enumerable``, ``auto_method``."""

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
    refine: int = 1,
    refine_theta: Optional[int] = None,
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

    ``auto`` enumerates chains up to 2^30 configurations, else convolves discretely with the
    moment-corrected kernel (``m.info()["auto_method"]`` says which). Releases the GIL."""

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

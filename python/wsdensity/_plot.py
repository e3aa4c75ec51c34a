"""Matplotlib pictures of a density (matplotlib is optional: ``pip install matplotlib``)."""

from __future__ import annotations

from typing import Any

import numpy as np


def plot(density: Any, ax: Any = None, *, marginal: str = "xy", **kwargs: Any) -> Any:
    """Draw a marginal of ``density`` with matplotlib and return the axes.

    ``marginal="xy"`` draws the xy-marginal ``∫ρ dθ`` as an image over the bin edges
    (x across, y up, like the CLI's ``xy.png``); ``marginal="theta"`` the θ-marginal against
    θ in ``[−π, π)``. Extra keyword arguments go to ``pcolormesh`` / ``plot``. Without
    matplotlib this raises ``ImportError`` naming the package to install; notebooks show a
    ``Density`` without it (``Density._repr_png_`` draws with the library's own renderer).
    """
    try:
        import matplotlib.pyplot as plt
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise ImportError("wsdensity.plot needs matplotlib: pip install matplotlib") from e
    if ax is None:
        _, ax = plt.subplots()
    factor = np.exp(density.log_factor)
    if marginal == "xy":
        g = density.grid
        xe = (g["i0"] + np.arange(g["nx"] + 1) - 0.5) * g["dx"]
        ye = (g["j0"] + np.arange(g["ny"] + 1) - 0.5) * g["dy"]
        mesh = ax.pcolormesh(xe, ye, (density.xy_marginal() * factor).T, shading="flat", **kwargs)
        ax.set_aspect("equal")
        ax.set_xlabel("x")
        ax.set_ylabel("y")
        ax.figure.colorbar(mesh, ax=ax, label="∫ρ dθ")
    elif marginal == "theta":
        order = np.argsort(density.theta)
        ax.plot(density.theta[order], (density.theta_marginal() * factor)[order], **kwargs)
        ax.set_xlabel("θ (rad)")
        ax.set_ylabel("∫∫ρ dx dy")
    else:
        raise ValueError(f'marginal must be "xy" or "theta", got {marginal!r}')
    ax.set_title(f"{density.metadata['spec']} — {density.method}")
    return ax

"""Draw an episode so far (output against reference, mode, input) as an RGB image."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["render_history"]


def render_history(history: dict[str, list[Any]], dt: float) -> NDArray[np.uint8]:
    """Return an (H, W, 3) uint8 image of the recorded ``t, y, y_h, u, mode`` lists."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.4, 4.8), dpi=80)
    canvas = FigureCanvasAgg(fig)
    ax_y, ax_m, ax_u = fig.subplots(3, 1, sharex=True, height_ratios=[3, 1, 2])
    t = np.asarray(history.get("t", []), dtype=float)
    ax_y.plot(t, history.get("y", []), label="y")
    ax_y.plot(t, history.get("y_h", []), "k--", label="y_h")
    ax_y.set_ylabel("output")
    ax_y.legend(loc="upper right", fontsize=8)
    ax_m.step(t, np.asarray(history.get("mode", []), dtype=float) + 1, where="post")
    ax_m.set_ylabel("mode")
    ax_u.step(t, history.get("u", []), where="post", color="C2")
    ax_u.set_ylabel("u")
    ax_u.set_xlabel("t [s]")
    fig.tight_layout()
    canvas.draw()
    rgba = np.asarray(canvas.buffer_rgba())
    return np.ascontiguousarray(rgba[..., :3])

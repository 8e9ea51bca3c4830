"""Matplotlib 3D view of a flight: the path, the reference point and the vehicle's arms."""

from __future__ import annotations

import numpy as np
from gymnasium.error import DependencyNotInstalled

ARM = 0.2  # m, Table 4


def _rotation(euler: np.ndarray) -> np.ndarray:
    phi, theta, psi = euler
    cf, sf, ct, st, cp, sp = np.cos(phi), np.sin(phi), np.cos(theta), np.sin(theta), np.cos(psi), np.sin(psi)
    return np.array(
        [
            [cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf],
            [sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf],
            [-st, ct * sf, ct * cf],
        ]
    )


class Renderer:
    """Draws frames; ``human`` shows a window, otherwise frames are returned as RGB arrays."""

    def __init__(self, path_points: np.ndarray, human: bool) -> None:
        """Set up the figure for a path given as ``(n, 3)`` points."""
        try:
            import matplotlib

            if not human:
                matplotlib.use("Agg", force=False)
            import matplotlib.pyplot as plt
        except ImportError as e:  # pragma: no cover - matplotlib is a declared dependency of [train]
            raise DependencyNotInstalled('matplotlib is not installed, run `pip install "quadgain[train]"`') from e
        self._plt = plt
        self.human = human
        self.fig = plt.figure(figsize=(4.8, 4.8), dpi=100)
        self.ax = self.fig.add_subplot(projection="3d")
        self.path = np.asarray(path_points)
        self.trail: list[np.ndarray] = []

    def draw(self, p: np.ndarray, euler: np.ndarray, p_ref: np.ndarray, t: float) -> np.ndarray:
        """Draw one frame and return it as ``(H, W, 3)`` uint8."""
        ax = self.ax
        ax.cla()
        ax.plot(self.path[:, 0], self.path[:, 1], self.path[:, 2], color="0.6", lw=1, label="reference path")
        self.trail.append(p.copy())
        trail = np.asarray(self.trail[-400:])
        ax.plot(trail[:, 0], trail[:, 1], trail[:, 2], color="tab:blue", lw=1.2, label="flown")
        ax.scatter(*p_ref, color="tab:red", s=12, label="reference")
        rot = _rotation(euler)
        for k in range(4):
            ang = np.pi / 4 + k * np.pi / 2
            tip = p + rot @ np.array([ARM * np.cos(ang), ARM * np.sin(ang), 0.0])
            ax.plot([p[0], tip[0]], [p[1], tip[1]], [p[2], tip[2]], color="k", lw=2)
        lo = np.minimum(self.path.min(axis=0), p) - 0.5
        hi = np.maximum(self.path.max(axis=0), p) + 0.5
        span = float((hi - lo).max())
        mid = (hi + lo) / 2
        ax.set_xlim(mid[0] - span / 2, mid[0] + span / 2)
        ax.set_ylim(mid[1] - span / 2, mid[1] + span / 2)
        ax.set_zlim(mid[2] - span / 2, mid[2] + span / 2)
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_zlabel("z [m]")
        ax.set_title(f"t = {t:5.2f} s")
        ax.legend(loc="upper left", fontsize=7)
        self.fig.canvas.draw()
        frame = np.asarray(self.fig.canvas.buffer_rgba())[:, :, :3].copy()
        if self.human:
            self._plt.pause(0.001)
        return frame

    def close(self) -> None:
        """Close the figure."""
        self._plt.close(self.fig)

"""Figures of a head model: microphone layout and transfer-function magnitudes."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from sim.geometry import Directions, ring_grid
from sim.head.base import frontmost_mic, nearest_mic

__all__ = ["plot_head_layout", "plot_transfer_magnitude", "frontmost_mic", "leftmost_mic"]


def _mpl():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def leftmost_mic(head) -> int:
    """Index of the microphone nearest to the left side (-x, phi = 180 deg)."""
    return nearest_mic(head, Directions.from_degrees([180.0], [90.0]))


def plot_head_layout(head, path) -> Path:
    """Three orthographic views of the microphones on the head, labelled by index.

    Top view (x-y, looking down), front view (looking at the face: the head's left,
    -x, appears on the right of the panel) and left-side view (y-z). Microphones on the
    far side of each view are drawn hollow; the facing direction +y is marked.
    """
    plt = _mpl()
    pos = np.asarray(head.mic_positions_m, dtype=float) * 100.0         # cm
    r = float(getattr(head, "radius", np.linalg.norm(pos, axis=1).max() / 100.0)) * 100.0
    # (horizontal axis, vertical axis, depth axis towards the viewer, sign flip of h)
    views = [
        ("top view (from +z)", 0, 1, 2, 1.0, "x (cm)  [left = -x]", "y (cm)  [front = +y]"),
        ("front view (facing the head)", 0, 2, 1, -1.0, "-x (cm)  [head's left ->]", "z (cm)"),
        ("left-side view (from -x)", 1, 2, 0, -1.0, "-y (cm)  [<- front]", "z (cm)"),
    ]
    fig, axes = plt.subplots(1, 3, figsize=(14, 5))
    t = np.linspace(0, 2 * np.pi, 200)
    for ax, (title, ih, iv, idp, sgn, xl, yl) in zip(axes, views):
        ax.plot(r * np.cos(t), r * np.sin(t), color="0.6", lw=1)
        h, v = sgn * pos[:, ih], pos[:, iv]
        depth = pos[:, idp] * (-1.0 if title.startswith("left") else 1.0)
        near = depth >= -1e-9
        ax.scatter(h[near], v[near], s=70, c="tab:red", edgecolor="k", zorder=3,
                   label="near side")
        ax.scatter(h[~near], v[~near], s=70, facecolor="white", edgecolor="tab:red",
                   zorder=3, label="far side")
        for i in range(pos.shape[0]):
            ax.annotate(str(i), (h[i], v[i]), xytext=(5, 5), textcoords="offset points",
                        fontsize=10, weight="bold" if near[i] else "normal")
        # facing direction +y
        face = np.zeros(3)
        face[1] = 1.0
        fh, fv = sgn * face[ih], face[iv]
        if abs(fh) + abs(fv) > 0:
            ax.annotate("", xy=(1.45 * r * fh, 1.45 * r * fv), xytext=(1.05 * r * fh, 1.05 * r * fv),
                        arrowprops=dict(arrowstyle="-|>", color="tab:blue", lw=2))
            ax.text(1.5 * r * fh, 1.5 * r * fv + (0.08 * r if fv == 0 else 0), "facing",
                    color="tab:blue", ha="center", va="bottom")
        else:
            ax.scatter([0], [0], marker="o", s=60, facecolor="none", edgecolor="tab:blue")
            ax.text(0, -0.12 * r, "facing\n(towards you)", color="tab:blue", ha="center",
                    va="top", fontsize=8)
        ax.set_aspect("equal")
        lim = 1.7 * r
        ax.set_xlim(-lim, lim)
        ax.set_ylim(-lim, lim)
        ax.set_title(title)
        ax.set_xlabel(xl)
        ax.set_ylabel(yl)
        ax.grid(alpha=0.3)
    axes[0].legend(loc="lower left", fontsize=8)
    fig.suptitle(f"{pos.shape[0]} microphones on a sphere of radius {r:.2f} cm")
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_transfer_magnitude(head, path, mics=None, fmax_hz: float = 8000.0,
                            n_freqs: int = 257, distance=None) -> Path:
    """20 log10 |H| over azimuth (horizontal plane) and frequency for two microphones.

    ``mics`` defaults to (frontmost, leftmost). ``distance`` is passed to
    ``head.transfer`` (``None``: the head's default).
    """
    plt = _mpl()
    from matplotlib.colors import TwoSlopeNorm

    if mics is None:
        mics = (frontmost_mic(head), leftmost_mic(head))
    mics = tuple(int(m) for m in mics)
    ring = ring_grid(90.0, 2.5)
    f = np.linspace(0.0, fmax_hz, n_freqs)
    H = head.transfer(f, ring, distance)[:, :, list(mics)]             # (F, M, 2)
    db = 20 * np.log10(np.maximum(np.abs(H), 1e-6))
    az = np.append(ring.azimuth_deg, 360.0)
    db = np.concatenate([db, db[:, :1]], axis=1)
    mic_dirs = Directions.from_vectors(head.mic_positions_m)
    vmax = max(6.5, float(np.ceil(db.max())))
    vmin = min(-15.0, float(np.floor(db.min())))
    fig, axes = plt.subplots(1, len(mics), figsize=(6.5 * len(mics), 5), sharey=True)
    axes = np.atleast_1d(axes)
    for k, (ax, m) in enumerate(zip(axes, mics)):
        im = ax.pcolormesh(az, f / 1000.0, db[:, :, k], shading="nearest", cmap="RdBu_r",
                           norm=TwoSlopeNorm(vcenter=0.0, vmin=vmin, vmax=vmax))
        ax.axvline(mic_dirs.azimuth_deg[m], color="k", ls="--", lw=1)
        ax.axvline(90.0, color="0.3", ls=":", lw=1)
        ax.set_title(f"mic {m} (phi {mic_dirs.azimuth_deg[m]:.0f} deg, "
                     f"theta {mic_dirs.theta_deg[m]:.0f} deg)")
        ax.set_xlabel("source azimuth phi (deg; 90 = front, 180 = left)")
        ax.set_xticks(np.arange(0, 361, 45))
    axes[0].set_ylabel("frequency (kHz)")
    dist = getattr(head, "source_distance", None) if distance is None else distance
    src = "plane wave" if dist is None else f"point source at {float(np.max(dist)):g} m"
    fig.suptitle(f"|H| re free field at the head centre, horizontal plane, {src} "
                 "(dashed: mic azimuth, dotted: front)")
    fig.tight_layout()
    cb = fig.colorbar(im, ax=axes.tolist(), shrink=0.9, pad=0.02)
    cb.set_label("dB")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path

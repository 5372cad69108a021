"""Figures for the book: stick figures, muscle curves, torque maps, kicks and their NLPs.

Every function draws into a Matplotlib ``Axes`` it is given (or a new figure) and returns the
figure, so notebooks stay one line per figure.
"""

from __future__ import annotations

import numpy as np

MUSCLE_COLOURS = {"HFL": "tab:blue", "GLU": "tab:orange", "HAM": "tab:green",
                  "RF": "tab:red", "VAS": "tab:purple"}


def _axes(ax=None, ncols=1, nrows=1, figsize=(6, 4), **kw):
    import matplotlib.pyplot as plt

    if ax is not None:
        return ax.figure, ax
    fig, ax = plt.subplots(nrows, ncols, figsize=figsize, **kw)
    return fig, ax


def draw_leg(leg, q, ax=None, color="k", alpha=1.0, label=None):
    """Stick figure of the leg at joint angles ``q = (hip_flexion, knee_flexion)``: the hip is
    at the origin, the leg hangs along -y, flexion swings it forward (+x)."""
    fig, ax = _axes(ax, figsize=(4, 5))
    points = np.array([[float(x), float(y)] for x, y in leg.chain.joint_positions(q)])
    ax.plot(points[:, 0], points[:, 1], "-o", color=color, alpha=alpha, lw=3, ms=5,
            label=label)
    ax.plot([-0.15, 0.15], [0.0, 0.0], color="0.5", lw=1)  # pelvis line (fixed)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m] (forward)")
    ax.set_ylabel("y [m]")
    return fig


def muscle_curves(ax=None):
    """Force-length, force-velocity and parallel elastic curves of :mod:`kicklib.muscle`."""
    from .muscle import force_length, force_velocity, parallel_elastic

    fig, axes = _axes(ax, ncols=2, figsize=(9, 3.4))
    lengths = np.linspace(0.3, 1.8, 300)
    axes[0].plot(lengths, force_length(lengths), label="active $f_L$")
    axes[0].plot(lengths, parallel_elastic(lengths), label="parallel elastic $f_{PE}$")
    axes[0].set(xlabel=r"fibre length $l_{CE}/l_{opt}$", ylabel=r"force / $F_{max}$",
                ylim=(0, 1.6))
    axes[0].legend()
    velocities = np.linspace(-1, 1, 300)
    axes[1].plot(velocities, force_velocity(velocities))
    axes[1].axvline(0, color="0.7", lw=0.8)
    axes[1].set(xlabel=r"fibre velocity $v_{CE}/(v_{max} l_{opt})$ (lengthening > 0)",
                ylabel=r"$f_V$")
    fig.tight_layout()
    return fig


def isometric_torque_maps(leg, n: int = 41):
    """Maximal isometric torque of each muscle over the hip-knee plane (gamma = 1, at rest)."""
    import matplotlib.pyplot as plt

    hip = np.linspace(0.0, 1.5, n)
    knee = np.linspace(-0.05, 1.5, n)
    H, K = np.meshgrid(hip, knee)
    torques = np.zeros((n, n, 5, 2))
    for i in range(n):
        for j in range(n):
            torques[i, j] = leg.isometric_torques([H[i, j], K[i, j]])
    fig, axes = plt.subplots(2, 5, figsize=(14, 5.5), sharex=True, sharey=True)
    for m, name in enumerate(leg.muscle_names):
        for j, joint in enumerate(leg.joint_names):
            ax = axes[j, m]
            values = torques[:, :, m, j]
            vmax = max(np.abs(torques[:, :, :, j]).max(), 1.0)
            im = ax.pcolormesh(np.degrees(H), np.degrees(K), values, cmap="RdBu_r",
                               vmin=-vmax, vmax=vmax, shading="auto")
            ax.set_title(f"{name}: {joint} torque", fontsize=9)
            if m == 0:
                ax.set_ylabel("knee flexion [deg]")
            if j == 1:
                ax.set_xlabel("hip flexion [deg]")
        fig.colorbar(im, ax=axes[j, :].tolist(), label=f"{leg.joint_names[j]} torque [Nm]",
                     shrink=0.9)
    return fig

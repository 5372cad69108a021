"""Figures for the book: stick figures, muscle curves, torque maps, kicks and their NLPs.

Every function draws into a Matplotlib ``Axes`` it is given (or a new figure) and returns the
figure, so notebooks stay one line per figure.
"""

from __future__ import annotations

import numpy as np

MUSCLE_COLOURS = {"HFL": "tab:blue", "GLU": "tab:orange", "HAM": "tab:green",
                  "RF": "tab:red", "VAS": "tab:purple"}


# FuncAnimation.to_jshtml links Font Awesome from a CDN for its button icons; the book must
# work offline, so the icons become Unicode symbols and the link is dropped.
_PLAYER_ICONS = {
    "fa fa-minus": "&minus;", "fa fa-fast-backward": "|&#x25C0;",
    "fa fa-step-backward": "&#x2039;", "fa fa-play fa-flip-horizontal": "&#x25C0;",
    "fa fa-pause": "&#x2016;", "fa fa-play": "&#x25B6;", "fa fa-step-forward": "&#x203A;",
    "fa fa-fast-forward": "&#x25B6;|", "fa fa-plus": "+",
}


def offline_player(html: str) -> str:
    """A ``to_jshtml`` frame player that needs no network (no CDN stylesheet)."""
    import re

    html = re.sub(r'<link rel="stylesheet"\s+href="https://[^"]*font-awesome[^"]*">', "", html)
    for cls, symbol in _PLAYER_ICONS.items():
        html = html.replace(f'<i class="{cls}"></i>', symbol)
    if "font-awesome" in html or "<i class=\"fa" in html:
        raise RuntimeError("matplotlib's frame player template changed: update offline_player")
    return html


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
    points = np.array([[float(x), float(y)] for x, y in leg.joint_positions(q)])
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


def joint_angles(solution, measured=None, ax=None, label="optimisation"):
    """Hip and knee angles over time (the paper's Figures 2 and 4): solid = optimisation,
    dashed = a measured kick (any object with ``t``, ``hip``, ``knee``), when given."""
    fig, axes = _axes(ax, ncols=2, figsize=(9, 3.4))
    t = np.linspace(0, solution.tf, 200)
    x = solution.state(t)
    for j, (axis, name) in enumerate(zip(axes, ("hip", "knee"))):
        axis.plot(t, np.degrees(x[j]), "-", color="k", label=label)
        if measured is not None:
            axis.plot(measured.t, np.degrees(getattr(measured, name)), "--", color="tab:red",
                      label="measurement")
        axis.set(xlabel="t [s]", ylabel=f"{name} flexion [deg]", title=name)
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    return fig


def activations(solution, muscle_names=("HFL", "GLU", "HAM", "RF", "VAS"), calcium=True):
    """Excitations u (solid) and calcium gamma (dashed) of the five muscles (paper Fig. 3/5)."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(muscle_names), figsize=(13, 2.8), sharey=True)
    t = np.linspace(0, solution.tf, 200)
    u, x = solution.control(t), solution.state(t)
    for i, (ax, name) in enumerate(zip(axes, muscle_names)):
        c = MUSCLE_COLOURS.get(name, "k")
        ax.plot(t, u[i], "-", color=c, label="excitation u")
        if calcium:
            ax.plot(t, x[4 + i], "--", color=c, label=r"calcium $\gamma$")
        ax.set(title=name, xlabel="t [s]", ylim=(-0.05, 1.05))
    axes[0].legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    return fig


def stick_frames(leg, solution, n: int = 9, ax=None):
    """Overlaid stick figures of a motion, light (early) to dark (late)."""
    fig, ax = _axes(ax, figsize=(4.5, 5))
    for k, t in enumerate(np.linspace(0, solution.tf, n)):
        q = solution.state([t])[:2, 0]
        draw_leg(leg, q, ax=ax, color=str(0.8 - 0.8 * k / (n - 1)))
    ax.set_title(f"t = 0 .. {solution.tf:.3f} s")
    return fig


def kick_animation(leg, solutions, labels=None, frames: int = 30):
    """A frame player (``FuncAnimation.to_jshtml``, works in static HTML): the stick figure of
    the first solution moving, beside the joint angles of all given solutions with a cursor
    at the current time."""
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation

    sols = solutions if isinstance(solutions, (list, tuple)) else [solutions]
    labels = labels or [f"tf = {s.tf:.3f} s" for s in sols]
    fig, (ax_leg, ax_q) = plt.subplots(1, 2, figsize=(8, 3.8))
    (line,) = ax_leg.plot([], [], "-o", lw=3, color="k")
    ax_leg.set(xlim=(-0.3, 0.95), ylim=(-0.95, 0.15), aspect="equal", xlabel="x [m]",
               ylabel="y [m]")
    tmax = max(s.tf for s in sols)
    for s in sols:
        t = np.linspace(0, s.tf, 100)
        ax_q.plot(t, np.degrees(s.state(t)[0]), color="tab:blue", alpha=0.4)
        ax_q.plot(t, np.degrees(s.state(t)[1]), color="tab:green", alpha=0.4)
    cursor = ax_q.axvline(0, color="k", lw=0.8)
    ax_q.set(xlabel="t [s]", ylabel="angle [deg] (blue hip, green knee)", xlim=(0, tmax))
    title = ax_leg.set_title("")
    fig.tight_layout()

    def update(k):
        s = sols[0]
        t = s.tf * k / (frames - 1)
        pts = np.array([[float(a), float(b)] for a, b in
                        leg.joint_positions(s.state([t])[:2, 0])])
        line.set_data(pts[:, 0], pts[:, 1])
        cursor.set_xdata([t, t])
        title.set_text(f"{labels[0]}, t = {t:.3f} s")
        return line, cursor, title

    anim = FuncAnimation(fig, update, frames=frames, interval=60, blit=False)
    html = offline_player(anim.to_jshtml(default_mode="once"))
    plt.close(fig)
    return html


def sweep_player(leg, solutions, labels, ylabel="angle [deg]", measured=None):
    """A frame player over a parameter sweep (e.g. effort weight c or grid size): frame i
    shows solution i's joint angles (and the measurement, if given)."""
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation

    fig, axes = plt.subplots(1, 2, figsize=(9, 3.4))
    lines = []
    for j, (ax, name) in enumerate(zip(axes, ("hip", "knee"))):
        if measured is not None:
            ax.plot(measured.t, np.degrees(getattr(measured, name)), "--", color="tab:red",
                    label="measurement")
        (ln,) = ax.plot([], [], "k-", label="optimisation")
        lines.append(ln)
        lo = min(np.degrees(s.x[j]).min() for s in solutions) - 5
        hi = max(np.degrees(s.x[j]).max() for s in solutions) + 5
        ax.set(xlim=(0, max(s.tf for s in solutions)), ylim=(lo, hi), xlabel="t [s]",
               ylabel=f"{name} {ylabel}", title=name)
    axes[0].legend(fontsize=8)
    title = fig.suptitle("")
    fig.tight_layout()

    def update(i):
        s = solutions[i]
        t = np.linspace(0, s.tf, 150)
        x = s.state(t)
        for j in range(2):
            lines[j].set_data(t, np.degrees(x[j]))
        title.set_text(labels[i])
        return (*lines, title)

    anim = FuncAnimation(fig, update, frames=len(solutions), interval=400)
    html = offline_player(anim.to_jshtml(default_mode="once"))
    plt.close(fig)
    return html


def sparsity(collocation, ax=None):
    """Sparsity of the NLP's constraint Jacobian and of the Lagrangian's Hessian."""
    fig, axes = _axes(ax, ncols=2, figsize=(9, 4.2))
    jac, hess = collocation.jacobian_sparsity, collocation.hessian_sparsity
    for axis, sp, name in ((axes[0], jac, "constraint Jacobian"),
                           (axes[1], hess, "Hessian of the Lagrangian (upper triangle)")):
        rows, cols = sp.get_triplet()
        axis.plot(cols, rows, ",", color="k")
        axis.set(xlim=(-1, sp.size2()), ylim=(sp.size1(), -1),
                 title=f"{name}: {sp.size1()}x{sp.size2()}, {sp.nnz()} nonzeros",
                 xlabel="variable")
        axis.title.set_fontsize(9)
    fig.tight_layout()
    return fig

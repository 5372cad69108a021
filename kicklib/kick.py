"""The paper's kicking problems (Stelzer & von Stryk, Sec. V).

* :func:`time_optimal_kick`: minimise tf from rest at q = (0.1, 0.15) to q1 = 0.8, q2 = -0.05,
  q2_dot = 0 (Sec. V.A).
* :func:`track_motion`: the analysis of a measured kick,
  J = integral (q1 - phi_hip)^2 + (q2 - phi_knee)^2 + c u'u dt (Sec. V.B).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from .collocation import Collocation, OptimalControlProblem, Solution
from .leg import Leg

KICK_START = (0.1, 0.15)          # q1(0), q2(0) [rad], at rest
KICK_GOAL = (0.8, -0.05)          # q1(tf), q2(tf) [rad], with q2_dot(tf) = 0
HIP_RANGE = (0.0, 1.5)            # 0 <= q1 <= 1.5
KNEE_RANGE = (-0.05, 1.5)         # -0.05 <= q2 <= 1.5
VELOCITY_LIMIT = 60.0             # |q_dot| <= 60 rad/s: not in the paper, never active
X_SCALE = (1.0, 1.0, 10.0, 10.0, 1.0, 1.0, 1.0, 1.0, 1.0)


def _leg_dynamics(leg: Leg):
    def dynamics(x, u, t, p):
        return leg.rhs(x, u)
    return dynamics


def kick_problem(leg: Leg | None = None, tf_guess: float = 0.3,
                 preactivation: float | None = None) -> OptimalControlProblem:
    """The time-optimal kick as an :class:`OptimalControlProblem` (paper Sec. V.A).

    gamma(0) is fixed to the leg's documented preactivation (0.01) unless given."""
    leg = leg or Leg()
    g0 = leg.preactivation if preactivation is None else preactivation
    x0 = np.array([*KICK_START, 0.0, 0.0, *([g0] * 5)])
    xf = np.full(9, np.nan)
    xf[[0, 1, 3]] = [KICK_GOAL[0], KICK_GOAL[1], 0.0]
    return OptimalControlProblem(
        nx=9, nu=5, dynamics=_leg_dynamics(leg),
        x_lower=[HIP_RANGE[0], KNEE_RANGE[0], -VELOCITY_LIMIT, -VELOCITY_LIMIT, *[0.0] * 5],
        x_upper=[HIP_RANGE[1], KNEE_RANGE[1], VELOCITY_LIMIT, VELOCITY_LIMIT, *[1.0] * 5],
        u_lower=np.zeros(5), u_upper=np.ones(5),
        x_initial=x0, x_final=xf, tf=None, tf_bounds=(0.02, 2.0), tf_guess=tf_guess,
        mayer=lambda xf_, tf, p: tf, x_scale=X_SCALE,
        state_names=leg.state_names, control_names=tuple(f"u_{m}" for m in leg.muscle_names))


@lru_cache(maxsize=16)
def _kick_transcription(N: int, solver: str, leg_key: int, options_key: tuple) -> Collocation:
    leg = _LEGS[leg_key]
    return Collocation(kick_problem(leg), N, solver, dict(options_key))


_LEGS: dict[int, Leg] = {}


def kick_transcription(N: int = 60, solver: str = "ipopt", leg: Leg | None = None,
                       options: dict | None = None) -> Collocation:
    """The kick's NLP on N grid points, built once per (N, solver, leg, options) and reused."""
    leg = leg or _default_leg()
    _LEGS[id(leg)] = leg
    return _kick_transcription(int(N), solver, id(leg), tuple(sorted((options or {}).items())))


@lru_cache(maxsize=1)
def _default_leg() -> Leg:
    return Leg()


def time_optimal_kick(N: int = 60, solver: str = "ipopt", leg: Leg | None = None,
                      guess: Solution | None = None, options: dict | None = None,
                      raise_on_failure: bool = True) -> Solution:
    """Solve the paper's time-optimal kick on N grid points from the paper's initial guess
    (linear interpolation of the boundary values, 0 otherwise; tf guess 0.3 s) or from
    ``guess``. Raises :class:`kicklib.SolveError` if the solver fails."""
    colloc = kick_transcription(N, solver, leg, options)
    return colloc.solve(guess, raise_on_failure=raise_on_failure)

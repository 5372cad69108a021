"""Analysis of a measured motion: synthetic recovery with known excitations, the effort
trade-off, the real CMU trials."""

import numpy as np
import pytest

from kicklib import Leg, mocap
from kicklib.kick import rms_error_deg, time_optimal_kick, track_motion


@pytest.fixture(scope="module")
def leg():
    return Leg()


@pytest.fixture(scope="module")
def synthetic(leg):
    """Known excitations u* and the motion they produce (no real data). u* is effort-optimal
    for its own motion (it solves a tracking problem with c0 = 1e-2 for a target derived from
    the time-optimal kick), so it is the least-effort control that produces that motion and
    re-analysing the motion with a small c must return it."""
    kick = time_optimal_kick(60)
    t = np.arange(0, kick.tf, 1 / 240)
    target = mocap.motion_from_samples(t, *kick.state(t)[:2], smoothing=False)
    truth = track_motion(target, c=1e-2, initial_calcium=leg.preactivation)
    sim = leg.simulate(lambda s: np.clip(truth.control([s])[:, 0], 0, 1), truth.x[:, 0], t[-1],
                       n_out=t.size)
    return truth, t, sim


def test_simulation_of_a_collocation_solution_matches_it(leg):
    """Integrating the collocated excitations forward reproduces the collocated states: the
    NLP's solution satisfies the dynamics, not just at the collocation points."""
    kick = time_optimal_kick(60)
    sim = leg.simulate(lambda s: np.clip(kick.control([s])[:, 0], 0, 1), kick.x[:, 0], kick.tf,
                       n_out=101)
    np.testing.assert_allclose(sim.x[:4], kick.state(sim.t)[:4], atol=2e-4)


def _errors(sol, truth):
    t = np.linspace(0, sol.tf, 300)
    angle = np.degrees(np.sqrt(np.mean((sol.state(t)[:2] - truth.state(t)[:2]) ** 2, axis=1)))
    excitation = np.sqrt(np.mean((sol.control(t) - truth.control(t)) ** 2, axis=1))
    return angle, excitation


def test_synthetic_recovery_without_noise(leg, synthetic):
    truth, t, sim = synthetic
    measured = mocap.motion_from_samples(t, sim.hip, sim.knee, smoothing=False)
    sol = track_motion(measured, c=1e-5, initial_calcium=leg.preactivation,
                       fix_initial_velocity=False)
    angle, excitation = _errors(sol, truth)
    assert np.all(angle < 0.05)            # degrees
    assert np.all(excitation < 0.06)       # excitations in [0, 1]


def test_synthetic_recovery_with_noise(leg, synthetic):
    truth, t, sim = synthetic
    rng = np.random.default_rng(7)
    noise = np.radians(0.3)
    measured = mocap.motion_from_samples(t, sim.hip + noise * rng.normal(size=t.size),
                                         sim.knee + noise * rng.normal(size=t.size), cutoff=30)
    sol = track_motion(measured, c=1e-4, initial_calcium=leg.preactivation,
                       fix_initial_velocity=False)
    angle, excitation = _errors(sol, truth)
    assert np.all(angle < 0.4)             # below the noise level of 0.3 deg per sample ...
    assert np.all(excitation < 0.25)       # ... and the excitations come back


def test_larger_effort_weight_smooths_more_and_tracks_less(cmu_dir):
    measured = mocap.load_cmu_kick("10_06")
    weights = [1e-4, 1e-3, 1e-2, 1e-1]
    sols = [track_motion(measured, c=c) for c in weights]
    rms = [sum(rms_error_deg(s, measured)) for s in sols]
    effort = [np.trapezoid(np.sum(s.control(np.linspace(0, s.tf, 400)) ** 2, axis=0),
                           np.linspace(0, s.tf, 400)) for s in sols]
    assert all(a < b for a, b in zip(rms, rms[1:])), rms
    assert all(a > b for a, b in zip(effort, effort[1:])), effort


@pytest.mark.parametrize("trial", mocap.TRIALS)
def test_real_trials_are_tracked(cmu_dir, trial):
    measured = mocap.load_cmu_kick(trial)
    sol = track_motion(measured)                                   # default c
    hip_rms, knee_rms = rms_error_deg(sol, measured)
    assert sol.success
    assert hip_rms < 3.0 and knee_rms < 3.0, (hip_rms, knee_rms)
    # plausible activations: the hip flexors drive the kick, the gluteus (a hip extensor)
    # stays nearly silent, the hamstrings brake the shank (the knee stops short of full
    # extension); the knee's extension itself comes mostly from the hip's whip
    names = ("HFL", "GLU", "HAM", "RF", "VAS")
    t = np.linspace(0, sol.tf, 200)
    gamma = dict(zip(names, sol.state(t)[4:]))
    u = dict(zip(names, sol.u))
    assert gamma["HFL"][:100].mean() > 0.5
    assert u["GLU"].max() < 0.25
    assert gamma["HAM"].max() > 0.3


def test_trial_10_06_default_accuracy_and_reuse(cmu_dir):
    measured = mocap.load_cmu_kick("10_06")
    first = track_motion(measured)
    hip_rms, knee_rms = rms_error_deg(first, measured)
    assert hip_rms < 3.0 and knee_rms < 3.0
    warm = track_motion(measured, c=2e-3, guess=first)            # same NLP, new c
    assert warm.success and warm.stats["build_time"] == first.stats["build_time"]


def test_bad_effort_weight(cmu_dir):
    with pytest.raises(ValueError, match="effort weight c = -1"):
        track_motion(mocap.load_cmu_kick("10_06"), c=-1)

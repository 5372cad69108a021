"""Independent checks of ABA, RNEA and CRBA: each against the others, closed forms, energy."""

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from kicklib import PlanarChain


def random_chain(n, rng):
    return PlanarChain(lengths=rng.uniform(0.2, 1.0, n), masses=rng.uniform(0.5, 5.0, n),
                       com=rng.uniform(0.05, 0.5, n), inertia=rng.uniform(0.01, 0.3, n))


@pytest.mark.parametrize("n", [1, 2, 3, 5, 10])
def test_rnea_inverts_aba_and_aba_equals_crba_solve(n):
    rng = np.random.default_rng(n)
    chain = random_chain(n, rng)
    for _ in range(5):
        q, qd, tau = rng.normal(size=n), rng.normal(size=n) * 2, rng.normal(size=n) * 10
        qdd = chain.aba(q, qd, tau)
        np.testing.assert_allclose(chain.rnea(q, qd, qdd), tau, atol=1e-10)
        M = chain.mass_matrix(q)
        np.testing.assert_allclose(M, M.T, atol=1e-12)
        assert np.all(np.linalg.eigvalsh(M) > 0)
        np.testing.assert_allclose(qdd, np.linalg.solve(M, tau - chain.bias(q, qd)), atol=1e-9)
        # CRBA columns are RNEA with unit accelerations and no velocity/gravity terms
        zero_g = PlanarChain(chain.lengths, chain.masses, chain.com, chain.inertia, gravity=0.0)
        for j in range(n):
            e = np.eye(n)[j]
            np.testing.assert_allclose(zero_g.rnea(q, np.zeros(n), e), M[:, j], atol=1e-10)


def test_two_link_closed_form():
    """Textbook double pendulum (e.g. Spong, Robot Modeling and Control, Sec. 7.4)."""
    l1, m1, m2, c1, c2, i1, i2, g = 0.44, 10.6, 4.3, 0.18, 0.26, 0.22, 0.09, 9.81
    chain = PlanarChain([l1, 0.45], [m1, m2], [c1, c2], [i1, i2], gravity=g)
    rng = np.random.default_rng(0)
    for _ in range(10):
        q1, q2, qd1, qd2, t1, t2 = rng.normal(size=6)
        m11 = i1 + i2 + m1 * c1**2 + m2 * (l1**2 + c2**2 + 2 * l1 * c2 * np.cos(q2))
        m12 = i2 + m2 * (c2**2 + l1 * c2 * np.cos(q2))
        m22 = i2 + m2 * c2**2
        h = m2 * l1 * c2 * np.sin(q2)
        cor = np.array([-h * (2 * qd1 * qd2 + qd2**2), h * qd1**2])
        grav = np.array([(m1 * c1 + m2 * l1) * g * np.sin(q1) + m2 * c2 * g * np.sin(q1 + q2),
                         m2 * c2 * g * np.sin(q1 + q2)])
        M = np.array([[m11, m12], [m12, m22]])
        np.testing.assert_allclose(chain.mass_matrix([q1, q2]), M, atol=1e-12)
        np.testing.assert_allclose(chain.bias([q1, q2], [qd1, qd2]), cor + grav, atol=1e-10)
        qdd = np.linalg.solve(M, np.array([t1, t2]) - cor - grav)
        np.testing.assert_allclose(chain.aba([q1, q2], [qd1, qd2], [t1, t2]), qdd, atol=1e-10)


def test_one_link_pendulum_and_kinematics():
    chain = PlanarChain([1.0], [2.0], [0.5], [0.1])
    # I_pivot qdd = -m g c sin q
    np.testing.assert_allclose(chain.aba([0.3], [0.0], [0.0]),
                               [-2 * 9.81 * 0.5 * np.sin(0.3) / (0.1 + 2 * 0.25)])
    (x0, y0), (x1, y1) = chain.joint_positions([np.pi / 2])
    assert (x0, y0) == (0.0, 0.0)
    np.testing.assert_allclose([x1, y1], [1.0, 0.0], atol=1e-15)


@pytest.mark.parametrize("n", [2, 4])
def test_energy_is_conserved_without_torques(n):
    rng = np.random.default_rng(10 + n)
    chain = random_chain(n, rng)
    x0 = np.concatenate([rng.normal(size=n), rng.normal(size=n)])

    def f(t, x):
        return np.concatenate([x[n:], chain.aba(x[:n], x[n:], np.zeros(n))])

    sol = solve_ivp(f, (0, 3.0), x0, method="DOP853", rtol=1e-11, atol=1e-12)
    energies = [chain.energy(x[:n], x[n:]) for x in sol.y.T]
    scale = np.ptp([chain.energy(x[:n], np.zeros(n)) for x in sol.y.T]) + 1.0
    assert np.ptp(energies) / scale < 1e-7
    # and the motion is not trivial
    assert np.ptp(sol.y[0]) > 0.1


@pytest.mark.parametrize("sym", [ca.SX, ca.MX])
def test_symbolic_matches_numeric(sym):
    rng = np.random.default_rng(3)
    n = 4
    chain = random_chain(n, rng)
    q, qd, u = sym.sym("q", n), sym.sym("qd", n), sym.sym("u", n)
    f = ca.Function("f", [q, qd, u], [chain.aba(q, qd, u), chain.rnea(q, qd, u),
                                      chain.mass_matrix(q), chain.energy(q, qd)])
    qv, qdv, uv = rng.normal(size=n), rng.normal(size=n), rng.normal(size=n)
    aba, rnea, M, energy = (np.array(o) for o in f(qv, qdv, uv))
    np.testing.assert_allclose(aba.ravel(), chain.aba(qv, qdv, uv), atol=1e-12)
    np.testing.assert_allclose(rnea.ravel(), chain.rnea(qv, qdv, uv), atol=1e-12)
    np.testing.assert_allclose(M, chain.mass_matrix(qv), atol=1e-12)
    np.testing.assert_allclose(energy.item(), chain.energy(qv, qdv), atol=1e-12)
    # exact derivatives: d(rnea)/d(qdd) = M
    J = ca.Function("J", [q, qd, u], [ca.jacobian(chain.rnea(q, qd, u), u)])
    np.testing.assert_allclose(np.array(J(qv, qdv, uv)), chain.mass_matrix(qv), atol=1e-12)


def test_batched_numpy_evaluation():
    rng = np.random.default_rng(4)
    chain = random_chain(3, rng)
    q, qd, tau = rng.normal(size=(3, 7)), rng.normal(size=(3, 7)), rng.normal(size=(3, 7))
    batched = chain.aba(q, qd, tau)
    assert batched.shape == (3, 7)
    for k in range(7):
        np.testing.assert_allclose(batched[:, k], chain.aba(q[:, k], qd[:, k], tau[:, k]))


def test_bad_chain_parameters():
    with pytest.raises(ValueError, match="masses\\[1\\]"):
        PlanarChain([1, 1], [1, -1], [0.5, 0.5], [0.1, 0.1])
    with pytest.raises(ValueError, match="'com' has 1 entries"):
        PlanarChain([1, 1], [1, 1], [0.5], [0.1, 0.1])
    with pytest.raises(ValueError, match="length 2"):
        PlanarChain([1, 1], [1, 1], [0.5, 0.5], [0.1, 0.1]).aba([0.0], [0.0, 0.0], [0.0, 0.0])

"""ABA (O(n)) against M^-1 via CRBA + a dense solve (O(n^3)) as the chain grows.

Both are evaluated as compiled CasADi SX functions (the way the optimal control problems use
them) and, for reference, through the NumPy path. Prints a table; median of several runs.

    python benchmarks/bench_aba.py
"""

import statistics
import time

import casadi as ca
import numpy as np

from kicklib import PlanarChain


def median_time(fn, repeats=7, inner=200):
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(inner):
            fn()
        times.append((time.perf_counter() - t0) / inner)
    return statistics.median(times)


K = 1000


def main():
    rng = np.random.default_rng(0)
    print(f"{'n':>4} {'ABA ops':>8} {'CRBA+solve ops':>15} {'ABA [us]':>9} "
          f"{'CRBA+solve [us]':>16} {'ratio':>6} {'ABA numpy [us]':>15}")
    for n in (2, 5, 10, 20, 30, 50):
        chain = PlanarChain(rng.uniform(0.2, 1, n), rng.uniform(1, 5, n),
                            rng.uniform(0.1, 0.5, n), rng.uniform(0.01, 0.3, n))
        q, qd, tau = (ca.SX.sym(s, n) for s in ("q", "qd", "tau"))
        aba = ca.Function("aba", [q, qd, tau], [chain.aba(q, qd, tau)])
        crba = ca.Function("crba", [q, qd, tau], [ca.solve(chain.mass_matrix(q),
                                                           tau - chain.bias(q, qd))])
        args = [rng.normal(size=n) for _ in range(3)]
        M = chain.mass_matrix(args[0])
        reference = np.linalg.solve(M, args[2] - chain.bias(args[0], args[1]))
        np.testing.assert_allclose(np.array(aba(*args)).ravel(), reference,
                                   rtol=1e-6 * np.linalg.cond(M))
        # evaluate K samples per call so that Python's call overhead does not dominate
        batch = [rng.normal(size=(n, K)) for _ in range(3)]
        aba_k, crba_k = aba.map(K), crba.map(K)
        t_aba = median_time(lambda f=aba_k, b=batch: f(*b), inner=3) / K
        t_crba = median_time(lambda f=crba_k, b=batch: f(*b), inner=3) / K
        t_np = median_time(lambda c=chain, a=args: c.aba(*a), inner=20)
        print(f"{n:>4} {aba.n_instructions():>8} {crba.n_instructions():>15} "
              f"{t_aba * 1e6:>9.1f} {t_crba * 1e6:>16.1f} {t_crba / t_aba:>6.2f} "
              f"{t_np * 1e6:>15.0f}")
    print(f"ops: CasADi SX instructions; times: per evaluation, median of 7 runs of a mapped "
          f"call over {K} samples (CasADi VM, no code generation); numpy: one call of the "
          f"NumPy path")


if __name__ == "__main__":
    main()

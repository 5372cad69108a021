"""Collocation vs control parameterisation (single shooting) on the time-optimal kick.

Same grids, same controls (piecewise linear on N points), same solver (IPOPT); shooting
integrates the states (RK4, 4 steps per interval) and gets its gradients by finite
differences (fd, as the 1990s methods) or by automatic differentiation through the integrator
(ad). Prints wall time (median of --repeats), iterations, forward simulations and the ratio
shooting / collocation. Runs that hit --time-limit report the limit.

    python benchmarks/bench_shooting.py [--grids 10 30 60 100] [--time-limit 120]
"""

import argparse
import statistics

from kicklib.kick import kick_transcription
from kicklib.shooting import shooting_kick


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--grids", type=int, nargs="+", default=[10, 30, 60, 100])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--time-limit", type=float, default=120.0)
    args = parser.parse_args()
    print(f"{'N':>4} {'method':>14} {'time[s]':>8} {'iters':>6} {'simulations':>11} "
          f"{'tf[s]':>8} {'ratio':>7}  status")
    for N in args.grids:
        colloc = kick_transcription(N)
        runs = [colloc.solve(raise_on_failure=False) for _ in range(args.repeats)]
        t_c = statistics.median(r.stats["solve_time"] for r in runs)
        r = runs[0]
        print(f"{N:>4} {'collocation':>14} {t_c:>8.3f} {r.stats['iterations']:>6} {'-':>11} "
              f"{r.tf:>8.5f} {1.0:>7.1f}  {r.stats['status']}")
        for grad in ("ad", "fd"):
            res = [shooting_kick(N, grad, time_limit=args.time_limit)
                   for _ in range(args.repeats)]
            t_s = statistics.median(x.solve_time for x in res)
            x = res[0]
            shown = f">{args.time_limit:.0f}" if x.status == "Time_Limit" else f"{t_s:.3f}"
            print(f"{N:>4} {'shooting-' + grad:>14} {shown:>8} {x.iterations:>6} "
                  f"{x.simulations:>11} {x.tf:>8.5f} {t_s / t_c:>7.1f}  {x.status}")
    print("\nsimulations: whole forward simulations of the leg over [0, tf] (value calls, plus "
          "n_variables + 1 per gradient for fd)")


if __name__ == "__main__":
    main()

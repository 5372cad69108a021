"""Analysis of a measured kick vs the free, time-optimal kick, in the same run.

Solve time (median of 5), iterations and RMS tracking error for each CMU trial and a sweep
of the effort weight c, then the paper's ratio: analysis time / time-optimal kick time at the
same N (the paper reports about 0.2).

    KICKLIB_DATA_DIR=../shared/data/cmu_subject10 python benchmarks/bench_track.py [--grid 60]
"""

import argparse
import statistics

from kicklib import mocap
from kicklib.kick import kick_transcription, rms_error_deg, track_motion, tracking_transcription


def median_solve(fn, repeats):
    runs = [fn() for _ in range(repeats)]
    times = [r.stats["solve_time"] for r in runs]
    return statistics.median(times), runs[0]


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--grid", type=int, default=60)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--weights", type=float, nargs="+", default=[1e-4, 1e-3, 1e-2, 1e-1])
    args = parser.parse_args()
    N = args.grid
    kick = kick_transcription(N)
    t_kick, kick_sol = median_solve(kick.solve, args.repeats)
    print(f"time-optimal kick, N = {N}: {t_kick:.3f} s, {kick_sol.stats['iterations']} "
          f"iterations, tf = {kick_sol.tf:.4f} s\n")
    print(f"{'trial':>6} {'c':>8} {'solve[s]':>8} {'iters':>5} {'ratio':>6} "
          f"{'hip RMS[deg]':>12} {'knee RMS[deg]':>13}  status")
    ratios = []
    for trial in mocap.TRIALS:
        measured = mocap.load_cmu_kick(trial)
        tracking_transcription(measured, N)                      # build once per trial
        for c in args.weights:
            t_track, sol = median_solve(lambda m=measured, c=c: track_motion(m, c=c, N=N),
                                        args.repeats)
            hip, knee = rms_error_deg(sol, measured)
            ratios.append(t_track / t_kick)
            print(f"{trial:>6} {c:>8.0e} {t_track:>8.3f} {sol.stats['iterations']:>5} "
                  f"{t_track / t_kick:>6.2f} {hip:>12.2f} {knee:>13.2f}  {sol.stats['status']}")
    print(f"\nratio analysis / time-optimal kick: median {statistics.median(ratios):.2f} "
          f"(min {min(ratios):.2f}, max {max(ratios):.2f}); the paper reports about 0.2")


if __name__ == "__main__":
    main()

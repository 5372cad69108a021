"""Command line: ``python -m kicklib kick --grid 60 [--solver ipopt] [--out kick.npz]
[--plot kick.png]``."""

from __future__ import annotations

import argparse
import sys


def _kick(args) -> int:
    from .collocation import SolveError
    from .kick import time_optimal_kick

    try:
        sol = time_optimal_kick(N=args.grid, solver=args.solver)
    except SolveError as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    s = sol.stats
    print(f"time-optimal kick, N = {s['N']} grid points, solver {s['solver']}")
    print(f"  tf                = {sol.tf:.5f} s")
    print(f"  status            = {s['status']} after {s['iterations']} iterations")
    print(f"  NLP size          = {s['n_variables']} variables, {s['n_constraints']} "
          f"nonlinear constraints")
    print(f"  build / solve     = {s['build_time']:.3f} s / {s['solve_time']:.3f} s")
    print(f"  collocation error = {sol.collocation_error.max():.2e} (max per interval)")
    if args.out:
        sol.save(args.out)
        print(f"  saved to {args.out}")
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")

        from . import plots

        fig1 = plots.joint_angles(sol)
        fig2 = plots.activations(sol)
        fig1.savefig(args.plot, dpi=120)
        stem = args.plot.rsplit(".", 1)
        fig2.savefig(f"{stem[0]}_activations.{stem[1] if len(stem) > 1 else 'png'}", dpi=120)
        print(f"  figures: {args.plot} (angles), "
              f"{stem[0]}_activations.{stem[1] if len(stem) > 1 else 'png'} (excitations)")
    return 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m kicklib",
                                     description="kicklib: muscle-driven kicking motions")
    sub = parser.add_subparsers(dest="command", required=True)
    kick = sub.add_parser("kick", help="solve the paper's time-optimal kick",
                          description="Solve the time-optimal kick of Stelzer & von Stryk by "
                                      "direct collocation and print tf, iterations, NLP size "
                                      "and times.")
    kick.add_argument("--grid", type=int, default=60, help="number of grid points N (>= 3)")
    kick.add_argument("--solver", choices=("ipopt", "sqpmethod"), default="ipopt",
                      help="NLP solver (sqpmethod: CasADi's SQP, closest to the paper's SNOPT)")
    kick.add_argument("--out", help="save the solution to this .npz file")
    kick.add_argument("--plot", help="save the joint-angle figure to this image file")
    args = parser.parse_args(argv)
    if args.command == "kick":
        if args.grid < 3:
            parser.error(f"--grid {args.grid}: the grid needs at least 3 points")
        return _kick(args)
    return 2


if __name__ == "__main__":
    sys.exit(main())

"""Interactive explorers for the book: sliders for the effort weight c and the grid size N.

The work happens in plain methods (:meth:`TrackingExplorer.update`,
:meth:`KickExplorer.update`) that tests call directly; the ipywidgets layer only wires
sliders to them (ipywidgets swallows exceptions raised inside callbacks, so nothing is
computed only there). Every re-solve warm-starts from the nearest solution computed so far.
"""

from __future__ import annotations

import math

from .collocation import Solution, SolveError
from .kick import kick_transcription, track_motion


class _Explorer:
    def __init__(self):
        self.solutions: dict[tuple, Solution] = {}
        self.last_error: str | None = None

    def _solve(self, key: tuple, distance, compute) -> Solution | None:
        """The solution for ``key``: recalled, or computed by ``compute(guess)`` warm-started
        from the nearest earlier key; None (with ``last_error``) if the solver fails."""
        if key not in self.solutions:
            guess = (self.solutions[min(self.solutions, key=lambda k: distance(k, key))]
                     if self.solutions else None)
            try:
                self.solutions[key] = compute(guess)
            except SolveError as err:
                self.last_error = str(err)
                return None
        self.last_error = None
        return self.solutions[key]

    def _show(self, output, sol, draw):
        import matplotlib.pyplot as plt

        output.clear_output(wait=True)
        with output:
            if sol is None:
                print(f"no solution: {self.last_error}")
            else:
                draw(sol)
                plt.show()


class TrackingExplorer(_Explorer):
    """Re-analyse a measured kick for any effort weight c and grid size N."""

    def __init__(self, measured, leg=None):
        super().__init__()
        self.measured, self.leg = measured, leg

    @staticmethod
    def _distance(a, b):
        return abs(math.log10(a[0]) - math.log10(b[0])) + abs(a[1] - b[1]) / 20

    def update(self, c: float, N: int) -> Solution | None:
        """Solve (or recall) the analysis for (c, N), warm-started from the nearest earlier
        solution. Returns None (and sets ``last_error``) if the solver fails."""
        return self._solve((float(c), int(N)), self._distance,
                           lambda guess: track_motion(self.measured, c=c, N=N, leg=self.leg,
                                                      guess=guess))

    def draw(self, sol: Solution):
        from . import plots
        from .kick import rms_error_deg

        fig = plots.joint_angles(sol, self.measured, label="analysis")
        hip, knee = rms_error_deg(sol, self.measured)
        fig.suptitle(f"c = {sol.parameters['c']:.1e}, N = {sol.N}: RMS hip {hip:.2f} deg, "
                     f"knee {knee:.2f} deg; solve {sol.stats['solve_time'] * 1e3:.0f} ms, "
                     f"{sol.stats['iterations']} iterations", fontsize=9)
        fig.tight_layout()
        plots.activations(sol)
        return fig

    def widget(self, c: float = 1e-3, N: int = 60):
        """Log-scale slider for c and a slider for N (live in Jupyter with a kernel)."""
        import ipywidgets as w

        c_slider = w.FloatLogSlider(value=c, base=10, min=-5, max=0, step=0.25,
                                    description="c", continuous_update=False)
        n_slider = w.IntSlider(value=N, min=10, max=120, step=10, description="grid N",
                               continuous_update=False)
        output = w.Output()

        def refresh(_=None):
            self._show(output, self.update(c_slider.value, n_slider.value), self.draw)

        c_slider.observe(refresh, names="value")
        n_slider.observe(refresh, names="value")
        refresh()
        return w.VBox([w.HBox([c_slider, n_slider]), output])


class KickExplorer(_Explorer):
    """The time-optimal kick for any grid size N."""

    def __init__(self, leg=None):
        super().__init__()
        self.leg = leg

    def update(self, N: int) -> Solution | None:
        """Solve (or recall) the kick on N points, warm-started from the nearest grid."""
        return self._solve((int(N),), lambda a, b: abs(a[0] - b[0]),
                           lambda guess: kick_transcription(N, leg=self.leg).solve(guess))

    def draw(self, sol: Solution):
        from . import plots

        fig = plots.joint_angles(sol)
        fig.suptitle(f"N = {sol.N}: tf = {sol.tf:.5f} s, {sol.stats['n_variables']} variables, "
                     f"{sol.stats['n_constraints']} constraints, solve "
                     f"{sol.stats['solve_time'] * 1e3:.0f} ms", fontsize=9)
        fig.tight_layout()
        return fig

    def widget(self, N: int = 60):
        import ipywidgets as w

        n_slider = w.IntSlider(value=N, min=5, max=200, step=5, description="grid N",
                               continuous_update=False)
        output = w.Output()

        def refresh(_=None):
            self._show(output, self.update(n_slider.value), self.draw)

        n_slider.observe(refresh, names="value")
        refresh()
        return w.VBox([n_slider, output])


def sweep(update, values) -> list[Solution]:
    """Solutions for a sequence of slider values (each warm-starting the next), e.g. for the
    precomputed frame player of the static HTML book."""
    out = []
    for v in values:
        sol = update(*v) if isinstance(v, tuple) else update(v)
        if sol is None:
            raise SolveError(f"no solution for {v}", "failed", None)
        out.append(sol)
    return out


__all__ = ["KickExplorer", "TrackingExplorer", "sweep"]

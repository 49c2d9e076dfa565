"""Figures, one module per kind of figure:

- :mod:`lfsmc.plot.run`: the paper's Figs. 3-7 for a run of the pair, and :func:`plot_run`,
  which writes them (or a formation's figures) for any run (``lfsmc plot``);
- :mod:`lfsmc.plot.formation`: a formation of ``[[robots]]``: trajectories with the links,
  every follower's errors, every robot's inputs;
- :mod:`lfsmc.plot.sweep`: a sweep's table as a heatmap or box plots (``lfsmc plot-sweep``);
- :mod:`lfsmc.plot.labels`: axis labels with the units of docs/metrics.md.

Every figure is drawn on matplotlib's non-interactive Agg backend (selected inside the
functions, never ``pyplot.show``) at :data:`DPI` dots per inch, at least 1,000 pixels wide,
and written atomically (aside, then renamed). The studies' scripts draw theirs alike, with
:func:`pyplot`, :func:`legend_outside` and :func:`save_figure`.
"""

from ._common import DPI, legend_outside, pyplot, reference_path, robot_colors
from ._common import save as save_figure
from .formation import FORMATION_FIGURES, LINK_INSTANTS, formation_figures
from .run import RUN_FIGURES, plot_run, run_figures
from .sweep import SWEEP_BINS, SWEEP_MAX_LEVELS, plot_sweep, plot_sweep_file, sweep_metric

__all__ = [
    "DPI",
    "FORMATION_FIGURES",
    "LINK_INSTANTS",
    "RUN_FIGURES",
    "SWEEP_BINS",
    "SWEEP_MAX_LEVELS",
    "formation_figures",
    "legend_outside",
    "plot_run",
    "plot_sweep",
    "plot_sweep_file",
    "pyplot",
    "reference_path",
    "robot_colors",
    "run_figures",
    "save_figure",
    "sweep_metric",
]

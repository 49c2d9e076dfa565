"""lfsmc.plot and ``lfsmc plot``: the paper's Figs. 3-7 for any run, a formation's figures,
a sweep's heatmaps and box plots; what they draw is the run's data, with units, legends in
words and off the data, at least 1,000 pixels wide."""

import math

import matplotlib
import numpy as np
import pandas as pd
import pytest

from figure_checks import assert_readable, assert_written_size, legends, png_size
from lfsmc import Scenario, simulate
from lfsmc.cli import main
from lfsmc.physics import achieved_velocity, singular_bearing, wheel_setpoints
from lfsmc.plot import (
    DPI,
    FORMATION_FIGURES,
    LINK_INSTANTS,
    RUN_FIGURES,
    formation_figures,
    plot_run,
    plot_sweep,
    run_figures,
)
from lfsmc.plot.formation import link_samples
from lfsmc.plot.labels import METRIC_UNITS, ROBOT_METRIC_UNITS, column_label, unit_of

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def short(s, t_final=4.0):
    return s.with_value("sim.t_final", t_final)


@pytest.fixture(scope="module")
def experiment_run():
    return simulate(short(Scenario.experiment()))


@pytest.fixture
def drawn():
    """Draws a run's figures (the builders plot_run saves) and closes them afterwards."""
    opened = []

    def draw(result):
        figures = list(formation_figures(result) if result.scenario.robots else run_figures(result))
        opened.extend(fig for _, fig in figures)
        return figures

    yield draw
    import matplotlib.pyplot as plt

    for fig in opened:
        plt.close(fig)


def test_plot_run_writes_the_five_figures_in_order(experiment_run, tmp_path, drawn):
    import matplotlib.pyplot as plt

    out = tmp_path / "new" / "dir"
    paths = plot_run(experiment_run, out)
    # Agg, chosen inside the function; nothing left open
    assert matplotlib.get_backend().lower() == "agg"
    assert plt.get_fignums() == []
    assert [p.name for p in paths] == list(RUN_FIGURES)
    assert RUN_FIGURES == (
        "fig3_trajectories.png",
        "fig4_leader_error.png",
        "fig5_leader_inputs.png",
        "fig6_formation.png",
        "fig7_follower_inputs.png",
    )
    figures = dict(drawn(experiment_run))
    for p in paths:
        assert p.parent == out
        data = p.read_bytes()
        assert data.startswith(PNG_MAGIC) and len(data) > 10_000
        assert_written_size(p, figures[p.name])  # the figure's size at lfsmc.plot.DPI, >= 1,000 px wide


def test_every_axis_has_units_and_desired_values_are_dashed_and_right(experiment_run, drawn):
    captured = drawn(experiment_run)
    assert [name for name, _ in captured] == list(RUN_FIGURES)
    with_desired = {}
    for name, fig in captured:
        assert fig.axes, name
        for ax in fig.axes:
            labels = [ax.get_ylabel()]
            if ax.get_subplotspec().is_last_row():  # the others share its x axis
                labels.append(ax.get_xlabel())
            for label in labels:
                assert label and "[" in label and "]" in label, (name, label)
            assert ax.get_legend() is not None, (name, ax.get_ylabel())
            # the desired values and limits: "desired (0)", "reference chi*", "d* = ...",
            # "alpha* = ...", "metrics band", "no-load speed"; always dashed
            desired = [
                line
                for line in ax.get_lines()
                if line.get_label().startswith(
                    ("desired", "reference", "$d^*$", "$\\alpha^*$", "metrics band", "$\\pm$ no-load")
                )
            ]
            for line in desired:
                assert line.get_linestyle() == "--", (name, line.get_label())
            with_desired[name] = with_desired.get(name, 0) + bool(desired)
        assert fig.axes[0].get_title().startswith(f"Fig. {name[3]}")
    # which panels show a desired value: the reference; zero error (x, y) and the band; d*
    # and alpha*; the wheels' no-load speed under each robot's inputs
    assert with_desired == {
        "fig3_trajectories.png": 1,
        "fig4_leader_error.png": 3,
        "fig5_leader_inputs.png": 1,
        "fig6_formation.png": 2,
        "fig7_follower_inputs.png": 1,
    }
    # ... and they are the scenario's
    figures = dict(captured)
    s = experiment_run.scenario
    d_ax, alpha_ax = figures["fig6_formation.png"].axes
    (d_star,) = [ln for ln in d_ax.get_lines() if "d^*" in ln.get_label()]
    assert np.all(np.asarray(d_star.get_ydata()) == s.formation.d_star)
    (a_star,) = [ln for ln in alpha_ax.get_lines() if "alpha^*" in ln.get_label()]
    assert np.allclose(np.asarray(a_star.get_ydata()), math.pi / 2)
    (ref,) = [ln for ln in figures["fig3_trajectories.png"].axes[0].get_lines() if "chi^*" in ln.get_label()]
    x, y = ref.get_xdata(), ref.get_ydata()
    assert np.allclose(np.hypot(x - s.reference.center[0], y - s.reference.center[1]), s.reference.radius)
    wheel_ax = figures["fig7_follower_inputs.png"].axes[2]
    limits = sorted({float(v) for ln in wheel_ax.get_lines() if ln.get_linestyle() == "--" for v in ln.get_ydata()})
    assert limits == [-s.plant.free_speed, s.plant.free_speed]


def test_achieved_velocity_and_wheel_setpoints():
    run = simulate(short(Scenario.paper(), 2.0))
    # ideal unicycles without disturbance: achieved == commanded (to RK4's error on an arc)
    got = achieved_velocity(run, "follower")
    assert np.all(np.isnan(got[-1]))
    np.testing.assert_allclose(got[:-1], run.u_follower[:-1], atol=1e-9)
    w = wheel_setpoints(run, "leader")
    r, b = run.scenario.robot.wheel_radius, run.scenario.robot.wheelbase
    np.testing.assert_allclose(r * (w[:, 0] + w[:, 1]) / 2, run.u_leader[:, 0], atol=1e-12)
    np.testing.assert_allclose(r * (w[:, 0] - w[:, 1]) / b, run.u_leader[:, 1], atol=1e-12)


def lines(ax):
    """An axes' lines by label (legend-less lines under their matplotlib names)."""
    return {ln.get_label(): ln for ln in ax.get_lines()}


def drawn_equals(line, x, y):
    """The line draws exactly (x, y) (NaN where the run has NaN)."""
    return np.array_equal(
        np.asarray(line.get_xdata(), dtype=float), np.asarray(x, dtype=float), equal_nan=True
    ) and np.array_equal(np.asarray(line.get_ydata(), dtype=float), np.asarray(y, dtype=float), equal_nan=True)


def check_run_figures(run, figures):
    """What each of Figs. 3-7 draws is the run's own arrays, with units, legends in words
    and off the data."""
    figs = dict(figures)
    assert list(figs) == list(RUN_FIGURES)
    t = run.t
    for name, fig in figures:
        assert_readable(fig, name)
    # Fig. 3: the front points and axle midpoints, start and end markers
    (ax,) = figs["fig3_trajectories.png"].axes
    drawn = lines(ax)
    assert drawn_equals(drawn["leader front point $\\chi_L$"], run.leader_front[:, 0], run.leader_front[:, 1])
    assert drawn_equals(drawn["follower front point $\\chi_F$"], run.follower_front[:, 0], run.follower_front[:, 1])
    assert drawn_equals(drawn["leader axle midpoint"], run.leader[:, 0], run.leader[:, 1])
    assert drawn_equals(drawn["follower axle midpoint"], run.follower[:, 0], run.follower[:, 1])
    assert drawn_equals(drawn["start (t = 0)"], run.leader_front[:1, 0], run.leader_front[:1, 1])
    if run.scenario.reference.kind != "circle":
        (ref,) = [ln for k, ln in drawn.items() if k.startswith("reference")]
        assert drawn_equals(ref, run.reference[:, 0], run.reference[:, 1])
    # Fig. 4: chi* - chi_L per component, its norm
    x_ax, y_ax, n_ax = figs["fig4_leader_error.png"].axes
    err = run.reference - run.leader_front
    assert drawn_equals(x_ax.get_lines()[0], t, err[:, 0]) and drawn_equals(y_ax.get_lines()[0], t, err[:, 1])
    norm = np.asarray(n_ax.get_lines()[0].get_ydata())
    positive = np.hypot(err[:, 0], err[:, 1]) > 0
    assert np.array_equal(norm[positive], np.hypot(err[:, 0], err[:, 1])[positive])
    assert n_ax.get_yscale() == "log"
    # Figs. 5 and 7: the held inputs, the achieved velocity, the wheels' set points
    for name, who in (("fig5_leader_inputs.png", "leader"), ("fig7_follower_inputs.png", "follower")):
        v_ax, w_ax, wheel_ax = figs[name].axes
        u, got, wheels = run[f"u_{who}"], achieved_velocity(run, who), wheel_setpoints(run, who)
        for c, ax in enumerate((v_ax, w_ax)):
            commanded, achieved = ax.get_lines()[:2]
            assert commanded.get_drawstyle() == "steps-post" and drawn_equals(commanded, t, u[:, c])
            assert drawn_equals(achieved, t, got[:, c])
        right, left = wheel_ax.get_lines()[:2]
        assert drawn_equals(right, t, wheels[:, 0]) and drawn_equals(left, t, wheels[:, 1])
    # Fig. 6: d, alpha, the singular bearing
    d_ax, alpha_ax = figs["fig6_formation.png"].axes
    assert drawn_equals(lines(d_ax)["$d$"], t, run.d)
    assert drawn_equals(lines(alpha_ax)["$\\alpha$"], t, run.alpha)
    (singular,) = [ln for k, ln in lines(alpha_ax).items() if k.startswith("singular bearing")]
    side = -1.0 if math.remainder(run.scenario.formation.alpha_star, 2 * math.pi) < 0 else 1.0
    assert drawn_equals(singular, t, side * singular_bearing(run.d, run.scenario.robot.l))


def test_the_figures_draw_the_runs_arrays(experiment_run, drawn):
    check_run_figures(experiment_run, drawn(experiment_run))


def test_a_defect_in_a_figure_fails_the_check(experiment_run, drawn):
    """The checks above see a wrong array, a label without its unit, a legend on the data."""
    figures = drawn(experiment_run)
    fig6 = dict(figures)["fig6_formation.png"]
    d_line = lines(fig6.axes[0])["$d$"]
    d_line.set_ydata(np.asarray(experiment_run.d) + 1e-12)
    with pytest.raises(AssertionError):
        check_run_figures(experiment_run, figures)
    d_line.set_ydata(experiment_run.d)
    check_run_figures(experiment_run, figures)
    fig6.axes[1].set_ylabel("alpha")
    with pytest.raises(AssertionError):
        check_run_figures(experiment_run, figures)
    fig6.axes[1].set_ylabel("$\\alpha$ [rad]")
    fig6.axes[1].legend(loc="center")
    with pytest.raises(AssertionError):
        check_run_figures(experiment_run, figures)


@pytest.mark.parametrize(
    "scenario",
    [
        Scenario.paper().with_value("reference.kind", "figure-eight").with_value("sim.t_final", 2.0),
        Scenario.paper().with_value("sim.t_final", 0.005),  # two samples
        Scenario.experiment()
        .with_value("disturbance.follower.kind", "sine")
        .with_value("disturbance.follower.amplitude", [0.01, 0.05])
        .with_value("sim.t_final", 1.0),
    ],
    ids=["figure-eight", "two-samples", "disturbed"],
)
def test_plot_run_handles_any_run(scenario, tmp_path, drawn):
    run = simulate(scenario)
    paths = plot_run(run, tmp_path)
    assert [p.name for p in paths] == list(RUN_FIGURES)
    figures = drawn(run)
    for p, (_, fig) in zip(paths, figures):
        assert_written_size(p, fig)
    check_run_figures(run, figures)
    if run.scenario.disturbance.follower.kind != "none":
        assert "sine disturbance on the follower" in figures[0][1].axes[0].get_title()


def test_plot_command_draws_a_saved_run(experiment_run, tmp_path, capsys):
    npz = tmp_path / "run.npz"
    experiment_run.save(npz)
    out = tmp_path / "figs"
    assert main(["plot", str(npz), "--out", str(out)]) == 0
    printed = capsys.readouterr().out.split()
    assert [p.rsplit("/", 1)[-1] for p in printed] == list(RUN_FIGURES)
    assert all((out / name).is_file() for name in RUN_FIGURES)


def test_plot_command_refuses_a_bad_file(tmp_path, capsys):
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a run")
    assert main(["plot", str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("lfsmc: error:") and err.count("\n") == 1


# ------------------------------------------------------------------ formations


@pytest.fixture(scope="module")
def wedge_run():
    from wedge import wedge

    return simulate(wedge(3.0))


def test_a_formation_gets_its_own_figures(wedge_run, tmp_path, drawn):
    import matplotlib.pyplot as plt

    paths = plot_run(wedge_run, tmp_path)
    assert plt.get_fignums() == []  # every figure closed once written
    assert [p.name for p in paths] == list(FORMATION_FIGURES)
    for p, (name, fig) in zip(paths, drawn(wedge_run)):
        assert p.name == name and p.stat().st_size > 10_000
        assert_written_size(p, fig)
        assert_readable(fig, name)
    assert not (tmp_path / RUN_FIGURES[0]).exists()


def test_the_formation_figures_draw_every_robot_and_link(wedge_run, drawn):
    captured = drawn(wedge_run)
    figures = dict(captured)
    assert list(figures) == list(FORMATION_FIGURES)
    r = wedge_run.robots
    for name, fig in captured:
        for ax in fig.axes:
            assert "[" in ax.get_ylabel() and ax.get_legend() is not None, (name, ax.get_ylabel())
    # trajectories: every robot's front points, and one link a follower at each instant,
    # from its leader's front point to its own
    (ax,) = figures["formation_trajectories.png"].axes
    drawn_lines = lines(ax)
    for i, n in enumerate(r.names):
        (label,) = [k for k in drawn_lines if k.startswith(f"{n} (")]
        assert drawn_equals(drawn_lines[label], r.fronts[:, i, 0], r.fronts[:, i, 1])
    assert drawn_lines["f3 (follows f1)"] is not None and "lead (root)" in drawn_lines
    links = [ln for ln in ax.get_lines() if len(ln.get_xdata()) == 2]
    samples = link_samples(len(r.t))
    assert len(samples) == len(LINK_INSTANTS) and samples[0] == 0 and samples[-1] == len(r.t) - 1
    assert len(links) == len(samples) * len(r.followers)
    want = {(tuple(r.fronts[k, r.leader_index[i]]), tuple(r.fronts[k, i])) for k in samples for i in r.followers}
    got = {tuple(map(tuple, np.column_stack([ln.get_xdata(), ln.get_ydata()]))) for ln in links}
    assert got == want
    # the front points at those instants, each instant's marker explained in words
    dots = [c for c in ax.collections if len(c.get_offsets()) == len(r.names)]
    assert [np.asarray(c.get_offsets()).tolist() for c in dots] == [r.fronts[k].tolist() for k in samples]
    (legend,) = legends(figures["formation_trajectories.png"])
    texts = [t.get_text() for t in legend.get_texts()]
    markers = {ln.get_label(): ln.get_marker() for ln in ax.get_lines() if ln.get_label().startswith("front points")}
    assert markers == {
        "front points at t = 0": "o",
        "front points at the links between": "D",
        f"front points at the end (t = {r.t[-1]:.3g} s)": "s",
    }
    assert all(m in texts for m in markers)
    # errors: e_d and e_alpha of every follower (none for the root), the root's error
    e_d, e_alpha, root = figures["formation_errors.png"].axes
    for c, ax in enumerate((e_d, e_alpha)):
        by_label = lines(ax)
        for i in r.followers:
            assert drawn_equals(by_label[r.names[i]], r.t, r.e_eta[:, i, c])
        assert "lead" not in by_label
    assert root.get_yscale() == "log"
    # inputs: every robot's v and omega, held over each sample
    for c, ax in enumerate(figures["formation_inputs.png"].axes):
        by_label = lines(ax)
        assert sorted(by_label) == sorted(r.names)
        for i, n in enumerate(r.names):
            assert by_label[n].get_drawstyle() == "steps-post" and drawn_equals(by_label[n], r.t, r.u[:, i, c])


def test_plot_command_draws_a_saved_formation(wedge_run, tmp_path, capsys):
    npz = tmp_path / "wedge.npz"
    wedge_run.save(npz)
    assert main(["plot", str(npz), "--out", str(tmp_path / "figs")]) == 0
    printed = capsys.readouterr().out.split()
    assert [p.rsplit("/", 1)[-1] for p in printed] == list(FORMATION_FIGURES)


# ------------------------------------------------------------------ sweeps, units


def metric_units_of_the_docs() -> dict[str, str]:
    """docs/metrics.md's table: name -> unit (a row's names share its units in turn; a name
    written `_alpha` continues the row's first name)."""
    from pathlib import Path

    text = (Path(__file__).resolve().parent.parent / "docs" / "metrics.md").read_text(encoding="utf-8")
    out = {}
    for line in text.splitlines():
        cells = [c.strip() for c in line.replace("\\|", "/").strip().strip("|").split("|")]  # an escaped | is text
        if len(cells) != 3 or not cells[0].startswith("`"):
            continue
        names = [n.strip("` ") for n in cells[0].split(",")]
        stem = names[0].rsplit("_", 1)[0]
        names = [stem + n if n.startswith("_") else n for n in names]
        units = [u.strip() for u in cells[1].split(",")] if "(" not in cells[1] else [cells[1]]
        assert len(names) % len(units) == 0, line
        for k, name in enumerate(names):
            out[name] = units[k % len(units)]
    return out


def test_every_metric_has_the_unit_of_docs_metrics():
    from lfsmc.simulate import METRIC_NAMES

    docs = metric_units_of_the_docs()
    assert set(METRIC_UNITS) == set(METRIC_NAMES) and set(METRIC_UNITS) <= set(docs)
    assert docs == METRIC_UNITS | ROBOT_METRIC_UNITS  # the run's metrics and the robots' own
    assert all(unit_of(name) == unit for name, unit in docs.items())
    assert column_label("rms_e_d") == "rms_e_d [m]" and column_label("rms_e_d.f1") == "rms_e_d.f1 [m]"
    assert column_label("singular_samples") == "singular_samples [samples]"
    assert column_label("chatter_hf_follower") == "chatter_hf_follower [-]"
    assert column_label("robots.f1.pose[2]") == "robots.f1.pose[2] [rad]" and column_label("collision") == "collision"


def sweep_frame(rms_e_d):
    """A sweep table's layout (run, seed, the swept columns, d0, alpha0, metrics, status)
    over a 3 x 3 grid of (a, b), without the run of cell (a = 2, b = 2)."""
    rows = [(a, b) for a in (0.1, 0.2, 0.3) for b in (1, 2, 3) if (a, b) != (0.3, 3)]
    return pd.DataFrame(
        {
            "run": np.arange(len(rows)),
            "seed": np.arange(len(rows)),
            "formation.d_star": [a for a, _ in rows],
            "follower.lambda[0]": [float(b) for _, b in rows],
            "d0": np.full(len(rows), 0.3),
            "alpha0": np.zeros(len(rows)),
            "rms_e_d": rms_e_d(rows),
            "status": ["converged"] * len(rows),
        }
    )


def test_a_heatmap_explains_its_grey_cells_and_keeps_its_legend_off_the_data(tmp_path):
    import matplotlib.pyplot as plt

    from lfsmc.plot.sweep import NO_RUN_COLOR, NO_VALUE_COLOR

    # the cell (0.1, 1) has a run, but no finite value; the cell (0.3, 3) no run
    frame = sweep_frame(lambda rows: [math.nan if (a, b) == (0.1, 1) else a * b * 1e-3 for a, b in rows])
    fig = plot_sweep(frame, x="formation.d_star", y="follower.lambda[0]", metric="rms_e_d")
    try:
        assert_readable(fig, "heatmap")
        (legend,) = legends(fig)
        assert [t.get_text() for t in legend.get_texts()] == [
            "no run in this cell",
            "runs, but none with a finite rms_e_d (stopped early)",
        ]
        ax = fig.axes[0]
        values, grey = ax.collections[:2]
        # the grey layer colours exactly the two empty cells, each by its reason
        faces = grey.get_facecolors()
        shown = np.ma.asarray(grey.get_array()).reshape(3, 3)
        assert np.ma.getmaskarray(shown).sum() == 7 and shown[0, 0] == 1.0 and shown[2, 2] == 0.0
        assert {matplotlib.colors.to_hex(f) for f in faces if f[3] > 0} == {NO_RUN_COLOR, NO_VALUE_COLOR}
        median = np.ma.asarray(values.get_array()).reshape(3, 3)
        assert median[1, 1] == pytest.approx(0.2 * 2 * 1e-3) and np.ma.getmaskarray(median)[2, 2]
        colorbar = [a for a in fig.axes if a.get_label() == "<colorbar>"]
        assert colorbar and colorbar[0].get_ylabel() == "median rms_e_d [m] of the runs in a cell"
        fig.savefig(tmp_path / "h.png", dpi=DPI)
        assert_written_size(tmp_path / "h.png", fig)
    finally:
        plt.close(fig)
    # with every cell filled there is nothing to explain
    full = plot_sweep(
        sweep_frame(lambda rows: [a * b for a, b in rows]).iloc[:6],
        x="formation.d_star",
        y="follower.lambda[0]",
        metric="rms_e_d",
    )
    try:
        assert legends(full) == []
    finally:
        plt.close(full)


@pytest.mark.parametrize("metric", ["rms_e_d", "success"])
def test_box_plots_and_rates_are_readable_and_wide_enough(tmp_path, metric):
    import matplotlib.pyplot as plt

    fig = plot_sweep(sweep_frame(lambda rows: [a * b for a, b in rows]), x="follower.lambda[0]", metric=metric)
    try:
        assert_readable(fig, metric)
        assert fig.axes[0].get_ylabel() == (
            "rms_e_d [m]" if metric == "rms_e_d" else "converged (success) [share of runs]"
        )
        fig.savefig(tmp_path / "b.png", dpi=DPI)
        assert png_size(tmp_path / "b.png")[0] >= 1000
    finally:
        plt.close(fig)


# ------------------------------------------------------------ tuning, comparison


@pytest.fixture(scope="module")
def small_comparison():
    pytest.importorskip("cma", reason='needs cma: pip install ".[tune]" (.[test] installs it)')
    from pathlib import Path

    from lfsmc.compare import compare

    return compare(Path(__file__).resolve().parent.parent / "studies" / "comparison_small.toml", workers=2)


def test_the_comparisons_figures_are_readable_with_few_conditions(small_comparison, tmp_path):
    """studies/comparison_small.toml's 3 conditions: both figures at least 1,000 pixels wide,
    the error's unit on the axes, the legend of the controllers below the panels."""
    import matplotlib.pyplot as plt

    from lfsmc.compare import report

    for name, build, save in (
        ("pareto", report.pareto_figure, report.plot_pareto),
        ("boxes", report.boxes_figure, report.plot_boxes),
    ):
        fig = build(small_comparison)
        try:
            assert_readable(fig, name)
            panels = [ax for ax in fig.axes if ax.get_visible()]
            assert len(panels) == 3 and panels[0].get_ylabel() == (
                "median rms_e_d [m]" if name == "pareto" else "rms_e_d [m]"
            )
            if name == "pareto":
                (legend,) = fig.legends
                assert [t.get_text() for t in legend.get_texts()] == [r.name for r in small_comparison.spec.rows]
                # the drawn points are the table's medians
                table = small_comparison.table
                rows = table[table["condition"] == small_comparison.spec.conditions[0].name]
                xy = np.concatenate([c.get_offsets() for c in panels[0].collections])
                assert sorted(xy[:, 0]) == sorted(rows["chatter_tv_follower_median"])
            assert_written_size(save(small_comparison, tmp_path / f"{name}.png"), fig, dpi=report._DPI)
        finally:
            plt.close(fig)


def test_the_tuning_history_is_readable(tmp_path):
    pytest.importorskip("cma", reason='needs cma: pip install ".[tune]" (.[test] installs it)')
    import matplotlib.pyplot as plt

    from lfsmc.tune import tune
    from lfsmc.tune.report import history_figure, plot_history
    from lfsmc.tune.spec import TuneSpec
    from tiny_tune import TINY_TUNE

    spec = TuneSpec.from_toml_string(TINY_TUNE.replace("generations = 2", "generations = 3"))
    result = tune(spec, workers=1)
    fig = history_figure(result)
    try:
        assert_readable(fig, "history")
        best = [ln for ln in fig.axes[0].get_lines() if ln.get_label() == "best so far"][0]
        assert np.array_equal(best.get_ydata(), result.history["best_so_far"])
        assert_written_size(plot_history(result, tmp_path / "cost.png"), fig)
    finally:
        plt.close(fig)

"""lfsmc.plot.plot_run and ``lfsmc plot``: the paper's Figs. 3-7 for any run."""

import math

import matplotlib
import numpy as np
import pytest
from lfsmc import Scenario, simulate
from lfsmc import plot as plot_module
from lfsmc.cli import main
from lfsmc.physics import achieved_velocity, wheel_setpoints
from lfsmc.plot import FORMATION_FIGURES, RUN_FIGURES, plot_run

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def short(s, t_final=4.0):
    return s.with_value("sim.t_final", t_final)


@pytest.fixture(scope="module")
def experiment_run():
    return simulate(short(Scenario.experiment()))


@pytest.fixture
def captured(monkeypatch):
    """Keeps every figure plot_run would save (with its file name) for inspection."""
    figures = []

    def keep(fig, path):
        figures.append((path.name, fig))
        return path  # kept open and unsaved: the labels are what is checked

    monkeypatch.setattr(plot_module, "_save", keep)
    yield figures
    import matplotlib.pyplot as plt

    for _, fig in figures:
        plt.close(fig)


def test_plot_run_writes_the_five_figures_in_order(experiment_run, tmp_path):
    out = tmp_path / "new" / "dir"
    paths = plot_run(experiment_run, out)
    assert [p.name for p in paths] == list(RUN_FIGURES)
    assert RUN_FIGURES == (
        "fig3_trajectories.png",
        "fig4_leader_error.png",
        "fig5_leader_inputs.png",
        "fig6_formation.png",
        "fig7_follower_inputs.png",
    )
    for p in paths:
        assert p.parent == out
        data = p.read_bytes()
        assert data.startswith(PNG_MAGIC) and len(data) > 10_000
    # Agg, chosen inside the function; nothing left open
    assert matplotlib.get_backend().lower() == "agg"
    import matplotlib.pyplot as plt

    assert plt.get_fignums() == []


def test_every_axis_has_units_and_desired_values_are_dashed_and_right(experiment_run, tmp_path, captured):
    plot_run(experiment_run, tmp_path)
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
                line for line in ax.get_lines()
                if line.get_label().startswith(("desired", "reference", "$d^*$", "$\\alpha^*$", "metrics band", "$\\pm$ no-load"))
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
def test_plot_run_handles_any_run(scenario, tmp_path):
    paths = plot_run(simulate(scenario), tmp_path)
    assert [p.name for p in paths] == list(RUN_FIGURES)
    assert all(p.read_bytes().startswith(PNG_MAGIC) for p in paths)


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


def test_a_formation_gets_its_own_figures(wedge_run, tmp_path):
    paths = plot_run(wedge_run, tmp_path)
    assert [p.name for p in paths] == list(FORMATION_FIGURES)
    assert all(p.read_bytes().startswith(PNG_MAGIC) and p.stat().st_size > 10_000 for p in paths)
    assert not (tmp_path / RUN_FIGURES[0]).exists()
    import matplotlib.pyplot as plt

    assert plt.get_fignums() == []


def test_the_formation_figures_draw_every_robot_and_link(wedge_run, tmp_path, captured):
    plot_run(wedge_run, tmp_path)
    figures = dict(captured)
    assert list(figures) == list(FORMATION_FIGURES)
    r = wedge_run.robots
    for name, fig in captured:
        for ax in fig.axes:
            assert "[" in ax.get_ylabel() and ax.get_legend() is not None, (name, ax.get_ylabel())
    # trajectories: every robot's front points, and one link a follower at each instant,
    # from its leader's front point to its own
    (ax,) = figures["formation_trajectories.png"].axes
    lines = {ln.get_label(): ln for ln in ax.get_lines()}
    for i, n in enumerate(r.names):
        (label,) = [k for k in lines if k.startswith(f"{n} (")]
        assert np.array_equal(lines[label].get_xdata(), r.fronts[:, i, 0])
    assert lines["f3 (follows f1)"] is not None and "lead (root)" in lines
    links = [ln for ln in ax.get_lines() if len(ln.get_xdata()) == 2]
    samples = plot_module._link_samples(len(r.t))
    assert len(samples) == len(plot_module.LINK_INSTANTS) and samples[0] == 0 and samples[-1] == len(r.t) - 1
    assert len(links) == len(samples) * len(r.followers)
    want = {(tuple(r.fronts[k, r.leader_index[i]]), tuple(r.fronts[k, i])) for k in samples for i in r.followers}
    got = {tuple(map(tuple, np.column_stack([ln.get_xdata(), ln.get_ydata()]))) for ln in links}
    assert got == want
    # errors: e_d and e_alpha of every follower (none for the root), the root's error
    e_d, e_alpha, root = figures["formation_errors.png"].axes
    for c, ax in enumerate((e_d, e_alpha)):
        drawn = {ln.get_label(): ln.get_ydata() for ln in ax.get_lines()}
        for i in r.followers:
            assert np.array_equal(drawn[r.names[i]], r.e_eta[:, i, c], equal_nan=True)
        assert "lead" not in drawn
    assert root.get_yscale() == "log"
    # inputs: every robot's v and omega
    v_ax, omega_ax = figures["formation_inputs.png"].axes
    assert sorted(ln.get_label() for ln in v_ax.get_lines()) == sorted(r.names)


def test_plot_command_draws_a_saved_formation(wedge_run, tmp_path, capsys):
    npz = tmp_path / "wedge.npz"
    wedge_run.save(npz)
    assert main(["plot", str(npz), "--out", str(tmp_path / "figs")]) == 0
    printed = capsys.readouterr().out.split()
    assert [p.rsplit("/", 1)[-1] for p in printed] == list(FORMATION_FIGURES)

"""lfsmc.animate and ``lfsmc animate``: a run, two robots or a formation, as a GIF or an
MP4 with round(fps * T / speed) + 1 frames, written atomically; bad options refused with
one line."""

from __future__ import annotations

import math

import numpy as np
import pytest
from PIL import Image

from lfsmc import Scenario, simulate
from lfsmc import animate as animate_module
from lfsmc.animate import Scene, animate_run, frame_count, frame_times
from lfsmc.cli import main
from wedge import wedge

DPI = 40  # small frames: the tests are about counts and content, not looks


@pytest.fixture(scope="module")
def pair_run():
    return simulate(Scenario.paper().with_value("sim.t_final", 2.0))


@pytest.fixture(scope="module")
def wedge_run():
    return simulate(wedge(1.0))


def frames(path) -> list[np.ndarray]:
    with Image.open(path) as im:
        out = []
        for j in range(im.n_frames):
            im.seek(j)
            out.append(np.asarray(im.convert("RGB")))
        return out


def test_the_frame_count_includes_t_zero_and_the_end():
    assert frame_count(2.0, 20.0, 1.0) == 41
    assert frame_count(2.0, 10.0, 2.0) == 11
    assert frame_count(0.005, 20.0, 1.0) == 1  # a run of two samples: one frame, t = 0
    times = frame_times(1.03, 20.0, 1.0)
    assert len(times) == frame_count(1.03, 20.0, 1.0) == 22
    assert times[0] == 0.0 and times[-1] == 1.03  # the last frame is clipped to the end
    assert np.allclose(np.diff(times[:-1]), 0.05)


@pytest.mark.parametrize("fps, speed", [(20.0, 1.0), (10.0, 2.0)])
def test_a_gif_has_the_frames_of_the_formula_and_they_differ(pair_run, tmp_path, fps, speed):
    out = animate_run(pair_run, tmp_path / "run.gif", fps=fps, speed=speed, dpi=DPI)
    assert out == tmp_path / "run.gif"
    with Image.open(out) as im:
        assert im.format == "GIF"
        assert im.n_frames == frame_count(2.0, fps, speed) == round(fps * 2.0 / speed) + 1
        assert im.info["duration"] == pytest.approx(1000.0 / fps, abs=10)
    pixels = frames(out)
    assert pixels[0].shape == (6 * DPI, round(6.4 * DPI), 3)
    assert not np.array_equal(pixels[0], pixels[-1])
    # every frame differs from the one before (the clock, the robots)
    assert all(not np.array_equal(a, b) for a, b in zip(pixels, pixels[1:]))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.gif"]  # no temporary file left


def test_an_mp4_is_written_with_the_frames_of_the_formula(pair_run, tmp_path):
    imageio_ffmpeg = pytest.importorskip("imageio_ffmpeg")
    out = animate_run(pair_run, tmp_path / "run.mp4", fps=10.0, speed=1.0, dpi=DPI)
    data = out.read_bytes()
    assert len(data) > 1000 and data[4:8] == b"ftyp"  # an ISO media file
    n, seconds = imageio_ffmpeg.count_frames_and_secs(str(out))
    assert n == frame_count(2.0, 10.0, 1.0) == 21
    assert seconds == pytest.approx(21 / 10.0, abs=0.11)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.mp4"]


def test_a_formation_animates_every_robot_where_the_run_has_it(wedge_run, tmp_path):
    r = wedge_run.robots
    s = wedge_run.scenario
    times = frame_times(1.0, 20.0, 1.0)
    scene = Scene(wedge_run, times, speed=1.0, trail=0.25, dpi=DPI)
    (legend,) = scene.fig.legends
    assert [t.get_text().split(" ")[0] for t in legend.get_texts()][2:] == list(r.names)
    for j in (0, 7, len(times) - 1):
        k = scene.draw(j)
        assert r.t[k] == pytest.approx(times[j], abs=s.sim.ts / 2)
        # the bodies: circles of body_radius at the axle midpoints
        assert np.array_equal(scene.bodies.get_offsets(), r.poses[k, :, :2])
        assert np.all(scene.bodies._widths == s.robot.body_radius) and np.all(
            scene.bodies._heights == s.robot.body_radius
        )
        # a link a follower, from its leader's front point to its own
        ends = {tuple(map(tuple, np.round(seg, 12))) for seg in scene.links.get_segments()}
        want = {
            (tuple(np.round(r.fronts[k, r.leader_index[i]], 12)), tuple(np.round(r.fronts[k, i], 12)))
            for i in r.followers
        }
        assert ends == want
        # the trails: every sample's front point of the last 0.25 s
        for i, trail in enumerate(scene.trails.get_segments()):
            assert np.array_equal(trail, r.fronts[max(0, k - round(0.25 / s.sim.ts)) : k + 1, i])
        # the wheels: wheelbase apart, across the heading; the noses from the midpoint to the front point
        hubs = np.array([w.vertices[:4].mean(axis=0) for w in scene.wheels.get_paths()]).reshape(len(r.names), 2, 2)
        assert np.allclose(np.linalg.norm(hubs[:, 1] - hubs[:, 0], axis=1), s.robot.wheelbase)
        assert np.allclose(hubs.mean(axis=1), r.poses[k, :, :2])
        assert np.array_equal(
            np.asarray(scene.noses.get_segments()), np.stack([r.poses[k, :, :2], r.fronts[k]], axis=1)
        )
        assert np.array_equal(scene.fronts.get_offsets(), r.fronts[k])
        assert scene.clock.get_text() == f"t = {times[j]:.2f} s"
    out = animate_run(wedge_run, tmp_path / "wedge.gif", fps=10.0, dpi=DPI)
    with Image.open(out) as im:
        assert im.n_frames == 11


def test_the_gif_holds_the_drawn_frames(wedge_run, tmp_path):
    """Frame by frame, the GIF (each frame the changed rectangle, the rest transparent) reads
    back as the drawn frame in the palette; the palette keeps the drawn colours."""
    times = frame_times(1.0, 10.0, 1.0)
    out = animate_run(wedge_run, tmp_path / "w.gif", fps=10.0, dpi=DPI, trail=0.3)
    scene = Scene(wedge_run, times, speed=1.0, trail=0.3, dpi=DPI)
    drawn = [scene.render(j).copy() for j in range(len(times))]
    palette = animate_module._palette(drawn[0])
    to_palette = animate_module._Indexer(palette)
    read = frames(out)
    assert len(read) == len(drawn)
    for j, (got, rgba) in enumerate(zip(read, drawn)):
        assert np.array_equal(got, palette[to_palette(rgba)]), j
        error = np.abs(got.astype(int) - rgba[:, :, :3])
        assert error.mean() < 3.0 and np.quantile(error, 0.999) < 48, (j, error.mean())


def test_whole_run_trails_drawn_in_pieces_look_as_drawn_at_once(wedge_run):
    times = frame_times(1.0, 10.0, 1.0)
    in_order = Scene(wedge_run, times, speed=1.0, trail=None, dpi=DPI)
    last = [in_order.render(j) for j in range(len(times))][-1].copy()
    at_once = Scene(wedge_run, times, speed=1.0, trail=None, dpi=DPI).render(len(times) - 1)
    differ = np.abs(last.astype(int) - at_once.astype(int)).max(axis=2) > 64
    assert differ.mean() < 0.002, differ.mean()  # a few pixels where pieces join
    # and the trails are there: the robots' colours along their paths
    assert (np.abs(last.astype(int) - in_order.render(0).astype(int)).max(axis=2) > 64).mean() > 0.01


def test_frames_are_streamed_to_the_file(wedge_run, tmp_path):
    """Each frame is written before the next one is drawn: nothing but the frame before is
    kept, whatever the run's length."""
    import io

    times = frame_times(1.0, 20.0, 1.0)
    scene = Scene(wedge_run, times, speed=1.0, trail=None, dpi=DPI)
    fh = io.BytesIO()
    sizes = []

    def watched():
        for frame in scene.frames():
            sizes.append(fh.tell())
            yield frame

    animate_module.write_gif(fh, watched(), scene.size, 20.0)
    assert len(sizes) == len(times) and all(b > a for a, b in zip(sizes[1:], sizes[2:]))


def test_a_progress_bar_on_request(pair_run, tmp_path, capsys):
    animate_run(pair_run, tmp_path / "p.gif", fps=5.0, dpi=DPI, progress=True)
    err = capsys.readouterr().err
    assert "animate" in err and "11/11" in err and "frame" in err
    animate_run(pair_run, tmp_path / "q.gif", fps=5.0, dpi=DPI)
    assert capsys.readouterr().err == ""


def test_the_defaults_per_format(pair_run, tmp_path):
    gif = animate_run(pair_run, tmp_path / "d.gif")
    with Image.open(gif) as im:
        assert im.size == (512, 480) == animate_module.frame_pixels(80)
        assert im.n_frames == frame_count(2.0, 10.0, 1.0) and im.info["duration"] == 100
    assert animate_module.DEFAULTS == {".gif": (10.0, 80), ".mp4": (25.0, 100)}
    assert animate_module.check_options(None, 1.0, None, None, suffix=".mp4") == (25.0, 1.0, None, 100)


def test_the_command_writes_and_says_what(wedge_run, tmp_path, capsys):
    npz = tmp_path / "w.npz"
    wedge_run.save(npz)
    out = tmp_path / "w.gif"
    out.write_bytes(b"an older file")
    assert (
        main(
            ["animate", str(npz), "--out", str(out), "--fps", "10", "--speed", "2", "--trail", "0.5", "--dpi", str(DPI)]
        )
        == 0
    )
    assert capsys.readouterr().out == f"wrote {out}: 6 frames at 10 frames/s (t = 0 to 1 s at x2 speed)\n"
    with Image.open(out) as im:
        assert im.n_frames == 6
    assert sorted(p.name for p in tmp_path.iterdir()) == ["w.gif", "w.npz"]


@pytest.mark.parametrize(
    "args, message",
    [
        (["--fps", "0"], "--fps: must be a number >= 0.01 and <= 100 [frames/s] (got 0.0)"),
        (["--fps", "nan"], "--fps: must be a number >= 0.01 and <= 100 [frames/s] (got nan)"),
        (["--fps", "500"], "--fps: must be a number >= 0.01 and <= 100 [frames/s] (got 500.0)"),
        (["--fps", "fast"], "argument --fps: invalid float value: 'fast'"),
        (["--speed", "-1"], "--speed: must be a finite number > 0, seconds of run a second of video (got -1.0)"),
        (["--speed", "inf"], "--speed: must be a finite number > 0"),
        (["--trail", "-0.5"], "--trail: must be a finite number >= 0 [s] (got -0.5)"),
        (["--dpi", "5"], "--dpi: must be a whole number from 20 to 400 (got 5)"),
        (["--speed", "1e-6"], "--fps, --speed: the animation would have 10000001 frames"),
        (["--out", "OUT/run.png"], 'the animation\'s format comes from its suffix, .gif or .mp4 (got ".png")'),
        (["--out", "OUT/nowhere/run.gif"], "no such folder"),
    ],
)
def test_bad_options_are_one_line_and_exit_2(wedge_run, tmp_path, capsys, args, message):
    npz = tmp_path / "w.npz"
    wedge_run.save(npz)
    args = [a.replace("OUT", str(tmp_path)) for a in args]
    argv = ["animate", str(npz), *([] if "--out" in args else ["--out", str(tmp_path / "x.gif")]), *args]
    try:
        code = main(argv)
    except SystemExit as exit_:  # argparse's own refusals
        code = exit_.code
    assert code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and ": error: " in err and message in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["w.npz"]  # nothing written


def test_a_file_that_is_not_a_run_is_refused(tmp_path, capsys):
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a run")
    assert main(["animate", str(bad), "--out", str(tmp_path / "x.gif")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("lfsmc: error:") and err.count("\n") == 1


def test_the_api_names_its_keywords(pair_run, tmp_path):
    with pytest.raises(Exception, match=r"^fps: must be a number >= 0.01"):
        animate_run(pair_run, tmp_path / "x.gif", fps=-1)
    with pytest.raises(Exception, match=r"^dpi: must be a whole number"):
        animate_run(pair_run, tmp_path / "x.gif", dpi=math.pi)


def test_an_mp4_without_imageio_ffmpeg_is_one_line(pair_run, tmp_path, monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)  # import fails
    with pytest.raises(
        Exception, match=r'^out: an \.mp4 \(or write a \.gif\): needs imageio-ffmpeg: pip install "\.\[animate\]"$'
    ):
        animate_run(pair_run, tmp_path / "x.mp4")
    assert list(tmp_path.iterdir()) == []

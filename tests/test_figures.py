"""Tests of the figures (rrrt_runtime/present/plots.py, animate.py): coincident curves stay visible and
say so, the thesis's figure numbers only on its circle, the GIF's size and real-time delays, the
workspace's boundary surface against its volume, the motor figure's framing of the drive's envelope.
"""
import numpy as np
import pytest
from matplotlib.patches import Circle, Rectangle
from test_cli import run

from rrrt_runtime import preset
from rrrt_runtime.analysis.workspace import Box, Cylinder, workspace
from rrrt_runtime.model.dynamics import inverse_dynamics
from rrrt_runtime.model.trajectory import circle, pick_and_place
from rrrt_runtime.present import plots


@pytest.fixture
def drawn(monkeypatch):
    """The figures the code under test saves, kept open (and unsaved) to be inspected."""
    figures = []
    monkeypatch.setattr(plots, "save_figure", lambda fig, path: figures.append(fig) or path)
    yield figures
    plt = plots.pyplot()
    for fig in figures:
        plt.close(fig)


def _legend_labels(ax):
    return [text.get_text() for text in ax.get_legend().get_texts()]


def _dashed(line):
    return line.get_linestyle() not in ("-", "solid")


def test_coincident_legs_are_dashed_on_top_and_named_in_the_legend():
    plt = plots.pyplot()
    # the pick-and-place moves in the plane y = 0, which the base's symmetry maps legs 2 and 3 onto
    tau = inverse_dynamics(preset("thesis-dynamics"), pick_and_place(samples=41)).tau
    fig, ax = plt.subplots()
    t = np.arange(len(tau))
    lines = plots.plot_curves(ax, [(t, tau[:, k], f"leg {k + 1}", {"color": f"C{k}"}) for k in range(3)])
    ax.legend()
    assert _legend_labels(ax) == ["leg 1", "leg 2", "leg 3 (= leg 2)"]
    assert not _dashed(lines[1]) and _dashed(lines[2]) and lines[2].get_zorder() > lines[1].get_zorder()
    plt.close(fig)


def test_distinct_curves_keep_their_style_and_copies_of_one_curve_all_show():
    plt = plots.pyplot()
    x = np.linspace(0, 1, 50)
    fig, ax = plt.subplots()
    # on the circle the legs' torques are shifted copies: not equal, so nothing is marked
    tau = inverse_dynamics(preset("thesis-dynamics"), circle(samples=41)).tau
    lines = plots.plot_curves(ax, [(x[:41], tau[:, k], f"leg {k + 1}", {}) for k in range(3)])
    assert not any(_dashed(line) for line in lines)
    assert [line.get_label() for line in lines] == ["leg 1", "leg 2", "leg 3"]
    zero = np.zeros_like(x)
    lines = plots.plot_curves(ax, [(x, zero, "T", {}), (x, zero, "M_y", {}), (x, np.sin(x), "M_z", {}),
                                   (x, zero, "V", {"marker": "o", "ls": ""})])
    assert [line.get_label() for line in lines] == ["T", "M_y (= T)", "M_z", "V (= T)"]
    assert _dashed(lines[1]) and not _dashed(lines[2])
    assert lines[3].get_markerfacecolor() == "none"  # a marker-only copy is drawn hollow
    plt.close(fig)


def test_the_thesis_figure_numbers_are_only_on_its_circle(tmp_path, drawn):
    assert plots.is_thesis_circle(circle()) and plots.is_thesis_circle(circle(samples=11))
    assert not plots.is_thesis_circle(circle(radius=0.3)) and not plots.is_thesis_circle(circle(duration=4.0))
    assert not plots.is_thesis_circle(pick_and_place())
    assert plots.energy_figure_name((circle(),), "L3") == plots.ENERGY_FIGURE
    for trajectories, parameter in (((pick_and_place(),), "L3"), ((circle(),), "L1"),
                                    ((circle(), pick_and_place()), "L3")):
        assert plots.energy_figure_name(trajectories, parameter) == plots.PLAIN_ENERGY_FIGURE
    for trajectory, thesis in (("circle", True), ("pick-and-place", False)):
        drawn.clear()
        out = tmp_path / trajectory
        code, _, err = run("dynamics", "--trajectory", trajectory, "--samples", 11, "--plot", out)
        assert code == 0, err
        titles = [fig.axes[0].get_title() for fig in drawn]
        assert len(titles) == 6 and all(title.startswith("Fig. 3-") == thesis for title in titles), titles
        names = plots.dynamics_figure_names(circle() if thesis else pick_and_place())
        assert all(name.startswith("fig3-") == thesis for name in names)


def test_the_animation_plays_in_real_time_and_is_wide(thesis_dynamics, tmp_path):
    from PIL import Image

    from rrrt_runtime.present.animate import MIN_FRAME_S, StickAnimation, frame_timing

    tr = circle(samples=26, duration=0.5)  # a quarter turn: a few frames suffice
    anim = StickAnimation(thesis_dynamics, tr.t, tr.p, title="circle")
    assert anim.slow == 1.0 and "real time" in anim.title.get_text()
    path = anim.save(tmp_path / "a.gif")
    with Image.open(path) as gif:
        assert gif.size[0] >= 800
        delays = []
        for i in range(gif.n_frames):
            gif.seek(i)
            delays.append(gif.info["duration"])
    # each frame is shown until the next one's time; the last one adds its own delay
    assert sum(delays[:-1]) == pytest.approx(1000 * tr.duration, abs=10)
    assert min(delays) >= 1000 * MIN_FRAME_S
    # too short for GIF delays: slowed down, by the factor the title states
    t = np.linspace(0.0, 0.01, 5)
    frames, delays, slow = frame_timing(t)
    assert slow > 1 and sum(delays[:-1]) == pytest.approx(1000 * slow * 0.01, abs=10)


def test_the_workspace_surface_encloses_its_volume(thesis_dynamics):
    from rrrt_runtime.analysis.workspace import workspace

    def area(T):
        return np.linalg.norm(np.cross(T[:, 1] - T[:, 0], T[:, 2] - T[:, 0]), axis=1).sum() / 2

    # a ball on a grid: within a cell's width of the true surface, the volume within area x step
    h, radius = 0.05, 1.0
    g = np.arange(-1.2, 1.2 + h / 2, h)
    X, Y, Z = np.meshgrid(g, g, g, indexing="ij")
    T = plots.marching_tetrahedra(X**2 + Y**2 + Z**2 <= radius**2, (g[0],) * 3, h)
    assert abs(plots.enclosed_volume(T) - 4 / 3 * np.pi * radius**3) <= area(T) * h
    assert np.abs(np.linalg.norm(T.reshape(-1, 3), axis=1) - radius).max() <= h
    result = workspace(thesis_dynamics, resolution=40)
    T = plots.workspace_surface(result)
    assert T[..., 2].min() == 0.0  # cut at the base plane as W+ is
    assert abs(plots.enclosed_volume(T) - result.volume) <= area(T) * result.step
    assert np.allclose(T.reshape(-1, 3).min(axis=0), result.bounds[0], atol=2 * result.step)
    assert np.allclose(T.reshape(-1, 3).max(axis=0), result.bounds[1], atol=2 * result.step)


def test_the_motor_figure_frames_the_envelope_and_the_operating_points(tmp_path, drawn):
    code, _, err = run("size", "--preset", "thesis-dynamics-servo", "--samples", 41, "--plot", tmp_path)
    assert code == 0, err
    (fig,) = drawn
    whole, zoom = fig.axes[:2]
    drive = preset("thesis-dynamics-servo").drive
    assert whole.get_xlim()[0] < -drive.max_speed and whole.get_xlim()[1] > drive.max_speed
    assert whole.get_ylim()[0] < -drive.peak_torque and whole.get_ylim()[1] > drive.peak_torque
    points = np.concatenate([line.get_xydata() for line in zoom.get_lines() if line.get_marker() not in ("None", "")])
    (x0, x1), (y0, y1) = zoom.get_xlim(), zoom.get_ylim()
    assert x0 < points[:, 0].min() and points[:, 0].max() < x1 and y0 < points[:, 1].min() and points[:, 1].max() < y1
    # framed by the points: they fill most of the frame
    assert np.ptp(points[:, 0]) > 0.7 * (x1 - x0) and np.ptp(points[:, 1]) > 0.7 * (y1 - y0)


def _overhang(fig):
    """How far (inches, left, bottom, right, top) what `fig` draws reaches beyond its edges."""
    fig.canvas.draw()
    drawn, frame = fig.get_tightbbox(fig.canvas.get_renderer()), fig.bbox_inches
    return (frame.x0 - drawn.x0, frame.y0 - drawn.y0, drawn.x1 - frame.x1, drawn.y1 - frame.y1)


@pytest.mark.parametrize("command", [
    ("plan", "--waypoint", -0.1, 0, 1, "--waypoint", -0.1, 0, 1.025, "--waypoint", 0.1, 0, 1.025, "--duration", 1,
     "--intervals", 12, "--rest"),
    ("plan", "--waypoint", -0.1, 0, 1, "--waypoint", 0.1, 0, 1, "--time-optimal", "--max-torque", 80, "--rest",
     "--intervals", 12),
    ("size", "--preset", "thesis-dynamics-servo", "--trajectory", "pick-and-place", "--samples", 41),
    ("simulate", "--trajectory", "pick-and-place", "--samples", 41),
    ("workspace", "--resolution", 24),
])
def test_no_figure_text_is_clipped(command, tmp_path, drawn):
    code, _, err = run(*command, "--plot", tmp_path)
    assert code == 0, err
    assert drawn
    for fig in drawn:
        assert max(_overhang(fig)) <= 0.01, [t.get_text() for t in fig.texts] or [ax.get_title() for ax in fig.axes]


@pytest.mark.parametrize("region", [Cylinder(0.2, 0.9, 1.1), Box(-0.1, 0.2, -0.15, 0.1, 0.9, 1.1)])
def test_the_region_figure_draws_the_regions_own_section(thesis_dynamics, tmp_path, drawn, region):
    """A cylinder's section is a circle of its radius, a box's a rectangle of its x and y extents."""
    plots.region_figure(workspace(thesis_dynamics, resolution=12), region, tmp_path / "r.png", "m", "region")
    top = drawn[-1].axes[1].patches[-1]
    if isinstance(region, Cylinder):
        assert isinstance(top, Circle) and top.radius == region.radius
    else:
        assert isinstance(top, Rectangle) and (top.get_width(), top.get_height()) == (region.x1 - region.x0,
                                                                                       region.y1 - region.y0)

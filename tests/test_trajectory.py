"""Tests of rrrt_runtime.model.trajectory: exact derivatives, the pick-and-place cycle, CSV input/output."""
import math

import numpy as np
import pytest

from rrrt_runtime.core.csvfile import split_label
from rrrt_runtime.core.errors import InputError, UnreachableError
from rrrt_runtime.model.trajectory import COLUMNS, HEADER, Trajectory, circle, from_csv, pick_and_place, to_csv

EPS = np.finfo(float).eps
# max |s'''(tau)| of each motion law on [0, 1]: cycloidal 4 pi^2 cos(2 pi tau), quintic 60 - 360 tau + 360 tau^2
MAX_JERK_FACTOR = {"cycloidal": 4.0 * math.pi**2, "quintic": 60.0}


def central_difference(f, h):
    """(f[i+1] - f[i-1]) / 2h at the interior samples."""
    return (f[2:] - f[:-2]) / (2.0 * h)


# --- circle ---------------------------------------------------------------------------------------

def test_circle_derivatives_match_finite_differences():
    radius, omega, samples = 0.2, math.pi, 2001
    tr = circle(radius=radius, omega=omega, samples=samples, centre=(0.05, -0.1))
    h = tr.t[1] - tr.t[0]
    # Central-difference truncation error <= h^2 max|f'''| / 6; for x = r cos(wt), |x'''| <= r w^3 and
    # |x''''| <= r w^4. Rounding adds about eps |f| / h; the factor 1.01 and 1e-12 cover both.
    tol_v = 1.01 * h**2 * radius * omega**3 / 6.0 + 1e-12
    tol_a = 1.01 * h**2 * radius * omega**4 / 6.0 + 1e-12
    assert np.abs(central_difference(tr.p, h) - tr.pd[1:-1]).max() <= tol_v
    assert np.abs(central_difference(tr.pd, h) - tr.pdd[1:-1]).max() <= tol_a


def test_circle_thesis_defaults_close_after_one_revolution():
    tr = circle()
    assert tr.name == "circle" and tr.t.shape == (201,) and tr.t[0] == 0.0 and tr.t[-1] == 2.0
    np.testing.assert_allclose(tr.p[0], [0.2, 0.0, 1.0], atol=1e-15)
    np.testing.assert_allclose(tr.p[-1], tr.p[0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(tr.pd[-1], tr.pd[0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(tr.pdd[-1], tr.pdd[0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(np.hypot(tr.p[:, 0], tr.p[:, 1]), 0.2, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(tr.p[:, 2], 1.0)
    # halfway round (t = 1 s) the platform is on the opposite side
    np.testing.assert_allclose(tr.p[100], [-0.2, 0.0, 1.0], rtol=0, atol=1e-12)


# --- pick and place -------------------------------------------------------------------------------

def _joints(cycle_time, share):
    tv, th = share * cycle_time / 4, (1 - share) * cycle_time / 2
    return np.cumsum([0, tv, th, tv, tv, th, tv])


def _max_jerk(law, lift, span, cycle_time, share):
    """Bound on |p'''| over the cycle: the law's max |s'''| times the largest distance / duration^3."""
    tv, th = share * cycle_time / 4, (1 - share) * cycle_time / 2
    return MAX_JERK_FACTOR[law] * max(lift / tv**3, span / th**3)


@pytest.mark.parametrize("law", ["cycloidal", "quintic"])
def test_pick_and_place_derivatives_are_continuous_and_match_finite_differences(law):
    lift, span, cycle_time, share, samples = 0.025, 0.305, 1.0, 0.25, 16001
    tr = pick_and_place(lift=lift, span=span, cycle_time=cycle_time, samples=samples, law=law,
                        direction_deg=30.0, vertical_share=share)
    h = tr.t[1] - tr.t[0]
    jerk = _max_jerk(law, lift, span, cycle_time, share)
    # p'' is Lipschitz with constant `jerk` (jerk jumps at the joints, so no h^2 bound for pdd):
    # FD of p errs by <= jerk h^2 / 6, FD of pd by <= jerk h / 2 (jerk bounds pd''). A jump in p, pd or
    # pdd at a joint would show up as an error of about half the jump at the neighbouring samples.
    tol_v = 1.01 * jerk * h**2 / 6 + 1e-10
    tol_a = 1.01 * jerk * h / 2 + 1e-10
    assert np.abs(central_difference(tr.p, h) - tr.pd[1:-1]).max() <= tol_v
    assert np.abs(central_difference(tr.pd, h) - tr.pdd[1:-1]).max() <= tol_a

    # At every joint (on a sample here: the joints are multiples of 1/16 s) the platform is at rest
    # and velocity and acceleration change by no more than their Lipschitz bounds to either side.
    max_acc = np.abs(tr.pdd).max()
    for tj in _joints(cycle_time, share)[1:-1]:
        j = int(np.flatnonzero(np.isclose(tr.t, tj, rtol=0, atol=h / 10))[0])
        np.testing.assert_allclose(tr.pd[j], 0.0, atol=1e-12)
        np.testing.assert_allclose(tr.pdd[j], 0.0, atol=1e-9)
        for side in (j - 1, j + 1):
            assert np.abs(tr.pd[side] - tr.pd[j]).max() <= max_acc * h
            assert np.abs(tr.pdd[side] - tr.pdd[j]).max() <= jerk * h


@pytest.mark.parametrize("law", ["cycloidal", "quintic"])
def test_pick_and_place_cycle_is_closed(law):
    tr = pick_and_place(law=law, samples=201, cycle_time=1.5)
    assert tr.t[0] == 0.0 and tr.t[-1] == 1.5
    np.testing.assert_allclose(tr.p[-1], tr.p[0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(tr.pd[-1], tr.pd[0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(tr.pdd[-1], tr.pdd[0], rtol=0, atol=1e-9)
    np.testing.assert_allclose(tr.p[0], [-0.305 / 2, 0.0, 1.0], rtol=0, atol=1e-15)


@pytest.mark.parametrize("law", ["cycloidal", "quintic"])
def test_pick_and_place_extents_are_lift_and_span(law):
    centre, deg, height = np.array([0.1, -0.05]), 120.0, 0.9
    tr = pick_and_place(lift=0.04, span=0.3, height=height, law=law, direction_deg=deg, centre=centre)
    u = np.array([math.cos(math.radians(deg)), math.sin(math.radians(deg))])
    rel = tr.p[:, :2] - centre
    along = rel @ u
    across = rel @ np.array([-u[1], u[0]])
    z = tr.p[:, 2]
    assert along.min() == pytest.approx(-0.15, abs=1e-12) and along.max() == pytest.approx(0.15, abs=1e-12)
    assert np.abs(across).max() <= 1e-12  # stays in the vertical plane at angle `deg`
    assert z.min() == pytest.approx(height, abs=1e-12) and z.max() == pytest.approx(height + 0.04, abs=1e-12)


def test_pick_and_place_timing_follows_vertical_share():
    # share 0.5 of a 2 s cycle: each vertical move takes 0.25 s, each horizontal move 0.5 s
    tr = pick_and_place(cycle_time=2.0, vertical_share=0.5, samples=17)  # samples every 0.125 s
    top_of_pick, top_of_place = [-0.1525, 0.0, 1.025], [0.1525, 0.0, 1.025]
    expected = {2: top_of_pick, 6: top_of_place, 8: [0.1525, 0.0, 1.0], 10: top_of_place, 14: top_of_pick}
    for i, point in expected.items():
        np.testing.assert_allclose(tr.p[i], point, rtol=0, atol=1e-12, err_msg=f"t = {tr.t[i]}")


def test_laws_differ():
    # the law argument is not ignored: mid-move velocities are 2 (cycloidal) and 1.875 (quintic) x mean
    cyc, qui = pick_and_place(law="cycloidal", samples=5), pick_and_place(law="quintic", samples=5)
    mean = 0.305 / 0.375
    assert cyc.pd[1, 0] == pytest.approx(2.0 * mean) and qui.pd[1, 0] == pytest.approx(1.875 * mean)


@pytest.mark.parametrize("call", [
    lambda: circle(radius=-0.1),
    lambda: circle(duration=0.0),
    lambda: circle(samples=1),
    lambda: circle(samples=20.0),
    lambda: circle(samples=True),
    lambda: circle(omega=math.inf),
    lambda: circle(centre=(0.0,)),
    lambda: pick_and_place(law="linear"),
    lambda: pick_and_place(vertical_share=0.0),
    lambda: pick_and_place(vertical_share=1.0),
    lambda: pick_and_place(lift=-0.01),
    lambda: pick_and_place(cycle_time=-1.0),
    lambda: pick_and_place(height=math.nan),
])
def test_bad_arguments_raise_input_error(call):
    with pytest.raises(InputError):
        call()


def test_trajectory_validation_and_read_only():
    t, p = np.array([0.0, 1.0]), np.zeros((2, 3))
    with pytest.raises(InputError, match="shape"):
        Trajectory("x", t, np.zeros((2, 2)), p, p)
    with pytest.raises(InputError, match="N >= 2"):
        Trajectory("x", [0.0], np.zeros((1, 3)), np.zeros((1, 3)), np.zeros((1, 3)))
    with pytest.raises(InputError, match="strictly increasing"):
        Trajectory("x", [1.0, 1.0], p, p, p)
    with pytest.raises(InputError, match="not finite"):
        Trajectory("x", t, p, p, np.array([[0, 0, 0], [0, np.inf, 0]]))
    with pytest.raises(UnreachableError, match="sample 2 of 2.*below the base"):
        Trajectory("x", t, [[0, 0, 1], [0, 0, 0]], p, p)  # p3 ≤ 0: outside W+ (spec §8)
    above = p + [0, 0, 1]
    tr = Trajectory("x", t, above, p, p)
    assert tr.duration == 1.0
    with pytest.raises(ValueError):
        tr.p[0, 0] = 1.0
    above[0, 0] = 5.0  # the caller's array stays writable and is not shared
    assert tr.p[0, 0] == 0.0


# --- CSV ------------------------------------------------------------------------------------------

def test_csv_round_trip_is_exact(tmp_path):
    rng = np.random.default_rng(1)
    n = 50
    t = np.cumsum(rng.uniform(1e-3, 1.0, n)) / 3.0
    p, pd, pdd = (rng.normal(size=(n, 3)) * 10.0 ** rng.integers(-300, 300, (n, 3)) for _ in range(3))
    p[:, 2] = np.abs(p[:, 2])  # above the base
    original = Trajectory("random", t, p, pd, pdd)
    path = to_csv(original, tmp_path / "sample_path.csv")
    back = from_csv(path)
    assert back.name == "sample_path"
    for field in ("t", "p", "pd", "pdd"):
        assert np.array_equal(getattr(back, field), getattr(original, field)), field
    tr = pick_and_place()
    back = from_csv(to_csv(tr, tmp_path / "pnp.csv"))
    assert all(np.array_equal(getattr(back, f), getattr(tr, f)) for f in ("t", "p", "pd", "pdd"))


def test_csv_tolerates_whitespace_comments_and_trailing_blank_lines(tmp_path):
    path = tmp_path / "loose.csv"
    path.write_text("# made by hand\n#\n t , x,y,z ,vx,vy,vz,ax,ay,az \r\n"
                    " 0, 1,2,3,4,5,6,7,8,9\r\n0.5 ,1,2,3,4,5,6,7,8, -9.5\n\n  \n")
    tr = from_csv(path)
    np.testing.assert_array_equal(tr.t, [0.0, 0.5])
    np.testing.assert_array_equal(tr.pdd[1], [7.0, 8.0, -9.5])


GOOD_ROW = "0.1,0,0,1,0,0,0,0,0,0"


@pytest.mark.parametrize("text, line, column", [
    ("t,x,y,z,vx,vy,vz,ax,ay,a_z\n0,0,0,1,0,0,0,0,0,0\n" + GOOD_ROW + "\n", 1, "az"),
    ("# comment\n\n# another\nt,x,y,Z,vx,vy,vz,ax,ay,az\n0,0,0,1,0,0,0,0,0,0\n", 4, "z"),
    ("t,x,y,z,vx,vy,vz,ax,ay\n0,0,0,1,0,0,0,0,0\n", 1, "az"),
    (HEADER + "\n0,0,0,1,0,0,0,0,0,0\n0.1,0,0,1,0,0,0,0,0\n", 3, "az"),
    (HEADER + "\n0,0,0,1,0,0,0,0,0,0\n0.1,0,0,1,0,0,0,0,0,0,7\n", 3, "az"),
    (HEADER + "\n0,0,0,1,0,0,0,0,0,0\n" + GOOD_ROW + "\n0.2,0,0,1,0,abc,0,0,0,0\n", 4, "vy"),
    (HEADER + "\n0,0,nan,1,0,0,0,0,0,0\n" + GOOD_ROW + "\n", 2, "y"),
    (HEADER + "\n0,0,0,1,0,0,0,1e999,0,0\n" + GOOD_ROW + "\n", 2, "ax"),
    (HEADER + "\n0,0,0,1,0,0,0,0,0,0\n0.1,0,0,1,0,0,0,0,0,0\n0.1,0,0,1,0,0,0,0,0,0\n", 4, "t"),
    (HEADER + "\n0.2,0,0,1,0,0,0,0,0,0\n" + GOOD_ROW + "\n", 3, "t"),
    (HEADER + "\n0,0,0,1,0,0,0,0,0,0\n\n" + GOOD_ROW + "\n", 3, "t"),
    (HEADER + "\n0,0,0,1,0,0,0,0,0,0\n# late comment\n", 3, "x"),
], ids=["header-field", "header-after-comments", "header-short", "too-few-fields", "too-many-fields",
        "not-a-number", "nan", "overflow-to-inf", "t-repeated", "t-decreasing", "blank-inside",
        "comment-after-header"])
def test_malformed_csv_names_file_line_and_column(tmp_path, text, line, column):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(InputError) as excinfo:
        from_csv(path)
    message = str(excinfo.value)
    assert str(path) in message
    assert f"line {line}" in message and f"line {line + 1}" not in message
    assert f"'{column}'" in message


def test_csv_header_error_says_what_is_expected_and_found(tmp_path):
    path = tmp_path / "bad.csv"
    path.write_text("time,x,y,z,vx,vy,vz,ax,ay,az\n")
    with pytest.raises(InputError) as excinfo:
        from_csv(path)
    assert HEADER in str(excinfo.value) and "time,x" in str(excinfo.value)


@pytest.mark.parametrize("text, words", [
    (None, "no such file"),
    ("", "empty"),
    ("\n  \n", "empty"),
    ("# only a comment\n", "no header"),
    (HEADER + "\n", "at least 2"),
    (HEADER + "\n" + GOOD_ROW + "\n", "at least 2"),
])
def test_missing_empty_or_too_short_csv(tmp_path, text, words):
    path = tmp_path / "short.csv"
    if text is not None:
        path.write_text(text)
    with pytest.raises(InputError) as excinfo:
        from_csv(path)
    assert str(path) in str(excinfo.value) and words in str(excinfo.value)


def test_to_csv_refuses_to_overwrite(tmp_path):
    path = tmp_path / "out.csv"
    to_csv(circle(samples=3), path)
    before = path.read_text()
    with pytest.raises(InputError, match="overwrite=True"):
        to_csv(circle(samples=5), path)
    assert path.read_text() == before
    to_csv(circle(samples=5), path, overwrite=True)
    assert from_csv(path).t.size == 5


def test_csv_columns_and_header_agree():
    """The header names every column with its unit (core.csvfile's convention)."""
    assert HEADER == "t [s],x [m],y [m],z [m],vx [m/s],vy [m/s],vz [m/s],ax [m/s^2],ay [m/s^2],az [m/s^2]"
    assert tuple(split_label(field) for field in HEADER.split(",")) == COLUMNS


def test_a_part_is_the_trajectory_of_its_samples_without_copies():
    tr = circle(samples=11)
    part = tr.part(3, 8)
    whole = Trajectory(tr.name, tr.t[3:8], tr.p[3:8], tr.pd[3:8], tr.pdd[3:8])  # built and checked anew
    for name in ("t", "p", "pd", "pdd"):
        np.testing.assert_array_equal(getattr(part, name), getattr(whole, name))
        assert np.shares_memory(getattr(part, name), getattr(tr, name)) and not getattr(part, name).flags.writeable
    assert part.name == tr.name and part.duration == whole.duration
    p, pd, pdd = part.motion(part.t, np)  # the motion is a function of time: it still gives the part's samples
    np.testing.assert_allclose(p, part.p, rtol=0, atol=1e-15)
    for start, stop in ((0, 1), (5, 5), (-1, 3), (9, 12)):
        with pytest.raises(InputError, match="at least 2"):
            tr.part(start, stop)


def test_only_frozen_arrays_that_own_their_data_are_kept_uncopied():
    t = np.array([0.0, 1.0, 2.0])
    p = np.tile([0.0, 0.0, 1.0], (3, 1))
    frozen = p.copy()
    frozen.setflags(write=False)
    base = np.tile([0.0, 0.0, 1.0], (3, 1))
    view = base[:]  # frozen, but a view of memory its owner can still change
    view.setflags(write=False)
    tr = Trajectory("still", t, p, frozen, view)
    assert not np.shares_memory(tr.t, t) and not np.shares_memory(tr.p, p) and t.flags.writeable
    assert tr.pd is frozen  # cannot change: nothing to copy
    base[0, 2] = 5.0
    assert tr.pdd[0, 2] == 1.0
    assert all(not getattr(tr, name).flags.writeable for name in ("t", "p", "pd", "pdd"))

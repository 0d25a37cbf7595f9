"""Attractor sets: zero crossings, closed-form radii (both stimuli, both models), level sets of
non-radial and two-source stimuli, and long simulations ending on the predicted rest set."""

import json
import math

import numpy as np
import pytest

import bvtheory as bv
from bvtheory._attractor import LEVEL_TOL, rest_set, zero_crossing, zero_crossings

G0, ETA = 4.0, 0.25
DELTA = 0.2


def r0_inverse_square(s0, g0=G0, eta=ETA):
    """S(r0) = s0 for S = g0/(1 + eta r^2): r0^2 = (g0/s0 - 1)/eta."""
    return math.sqrt((g0 / s0 - 1) / eta)


def r0_inverse_distance(s0, g0=G0, eta=ETA):
    """S(r0) = s0 for S = g0/sqrt(1 + eta r^2): r0^2 = ((g0/s0)^2 - 1)/eta."""
    return math.sqrt(((g0 / s0) ** 2 - 1) / eta)


CLOSED_FORMS = [(bv.inverse_square, r0_inverse_square), (bv.inverse_distance, r0_inverse_distance)]


# ------------------------------------------------------------------------ zero crossings


def test_zero_crossing_linear_and_cos():
    assert zero_crossing(bv.linear(s0=3.0), 0.0, 4.0) == 3.0
    assert zero_crossing(bv.linear(s0=4.0), 0.0, 4.0) == 4.0  # at the end of the range: the source
    cr = zero_crossings(bv.Connection.from_expr("cos(s)"), 0.0, 8.0)
    assert [c.direction for c in cr] == ["down", "up", "down"]
    assert np.allclose([c.s for c in cr], [np.pi / 2, 3 * np.pi / 2, 5 * np.pi / 2], atol=1e-12)
    assert np.allclose([c.slope for c in cr], [-1.0, 1.0, -1.0], atol=1e-12)
    assert zero_crossing(bv.Connection.from_expr("cos(s)"), 2.0, 8.0) == pytest.approx(5 * np.pi / 2, abs=1e-12)


def test_zero_crossing_rbf_against_brentq():
    from scipy.optimize import brentq

    F = bv.RBF([3.0, 2.0, 1.0, -0.5, -2.0], s_max=4.0)
    s0 = zero_crossing(F, 0.0, 4.0)
    assert s0 == pytest.approx(brentq(lambda s: float(F(s)), 2.0, 3.0, xtol=1e-15), abs=1e-12)
    assert abs(float(F(s0))) < 1e-12


def test_no_crossing_and_increasing():
    assert zero_crossing(bv.linear(s0=5.0), 0.0, 4.0) is None           # F > 0 everywhere
    assert zero_crossing(bv.linear(s0=3.0, k=-1.0), 0.0, 4.0) is None   # vehicle 3b: - to + only
    assert [c.direction for c in zero_crossings(bv.linear(s0=3.0, k=-1.0), 0.0, 4.0)] == ["up"]
    assert zero_crossings(bv.Connection.from_expr("1 + s**2"), 0.0, 4.0) == []
    # touching zero without a sign change is no crossing
    assert zero_crossings(bv.Connection.from_expr("(s - 2)**2"), 0.0, 4.0) == []


def test_zero_crossing_of_a_flat_zero_does_not_crash():
    """(pi - s)^3 is so flat at pi that brentq runs out of steps; bisection finishes the job."""
    s0 = zero_crossing(bv.Connection.from_expr("(pi - s)**3"), 0.3, 4.0)
    assert s0 == pytest.approx(math.pi, abs=1e-12)


def test_zero_crossing_validation():
    with pytest.raises(ValueError, match="`s_hi` must be > `s_lo`"):
        zero_crossing(bv.linear(s0=3.0), 2.0, 1.0)
    with pytest.raises(TypeError, match="`connection`"):
        zero_crossing(lambda s: s, 0.0, 1.0)


# ------------------------------------------------------------------------ closed forms


@pytest.mark.parametrize("make, r0_of", CLOSED_FORMS)
@pytest.mark.parametrize("s0", [1.0, 2.0, 3.0, 3.9])
def test_radial_closed_forms_both_models(make, r0_of, s0):
    veh = bv.Vehicle(make(G0, ETA), bv.linear(s0=s0, k=1.0), delta=DELTA, d=0.2)
    r0 = r0_of(s0)
    cont = bv.attractor(veh, "continuous")
    assert (cont.kind, cont.method) == ("curve", "symbolic")
    assert cont.radius == pytest.approx(r0, abs=1e-12)
    two = bv.attractor(veh, "two-sensor")
    assert two.radius == pytest.approx(math.sqrt(r0**2 - DELTA**2 / 4), abs=1e-12)
    # every point: continuous on S = s0; two-sensor: both sensors on S = s0, heading to the source
    S = veh.stimulus
    assert np.max(np.abs(S(*cont.points.T) - s0)) < 1e-8
    th = two.headings
    ep = np.column_stack([-np.sin(th), np.cos(th)])
    for side in (-1, 1):
        sensor = two.points + side * DELTA / 2 * ep
        assert np.max(np.abs(S(*sensor.T) - s0)) < 1e-8
    u = np.column_stack([np.cos(th), np.sin(th)])
    assert np.all(np.sum(u * two.points, axis=1) < 0)  # facing the source (at the origin)
    json.dumps(two.to_dict())


def test_two_sensor_circle_smaller_than_half_delta_is_none():
    s0 = 3.999  # r0 = 0.0316 < delta/2 = 0.1
    veh = bv.Vehicle(bv.inverse_square(), bv.linear(s0=s0), delta=DELTA)
    assert bv.attractor(veh, "continuous").radius == pytest.approx(r0_inverse_square(s0), abs=1e-12)
    att = bv.attractor(veh, "two-sensor")
    assert att.kind == "none" and "delta/2" in att.reason


def test_zero_at_source():
    veh = bv.Vehicle(bv.inverse_square(), bv.linear(s0=4.0))
    cont = bv.attractor(veh, "continuous")
    assert cont.kind == "point" and cont.all_headings and cont.radius == 0.0
    assert cont.points.tolist() == [[0.0, 0.0]]
    assert json.loads(json.dumps(cont.to_dict()))["headings"] == [None]
    two = bv.attractor(veh, "two-sensor")
    assert two.kind == "none" and "no rest pose" in two.reason
    assert np.all(np.isinf(two.distance([[0.0, 0.0]])))


def test_f_never_zero_and_vehicle_3b():
    for F in (bv.linear(s0=5.0), bv.Connection.from_expr("exp(-s)")):
        att = bv.attractor(bv.Vehicle(bv.inverse_square(), F))
        assert att.kind == "none" and att.s0 is None and "never changes sign" in att.reason
    att = bv.attractor(bv.Vehicle(bv.inverse_square(), bv.linear(s0=3.0, k=-1.0)), "continuous")
    assert att.kind == "none" and "3b" in att.reason


# ------------------------------------------------------------------------ level sets


@pytest.mark.parametrize("model", ["continuous", "two-sensor"])
def test_level_set_from_expr_matches_ellipse(model):
    """S = 4/(1 + 0.25 (x^2 + 2 y^2)) = 3: the ellipse x^2 + 2 y^2 = 4/3."""
    S = bv.Stimulus.from_expr("4/(1 + 0.25*(x**2 + 2*y**2))")
    assert not S.is_radial
    veh = bv.Vehicle(S, bv.linear(s0=3.0), delta=DELTA)
    att = bv.attractor(veh, model)
    assert (att.kind, att.method, len(att.curves), att.closed) == ("curve", "level-set", 1, (True,))
    assert att.points.shape == (200, 2)
    if model == "continuous":
        x, y = att.points.T
        assert np.max(np.abs(x**2 + 2 * y**2 - 4 / 3)) < 1e-9
        g = S.gradient(x, y)
        assert np.allclose(att.headings, np.arctan2(g[:, 1], g[:, 0]))
    assert att.level_residual < LEVEL_TOL


@pytest.mark.parametrize("model", ["continuous", "two-sensor"])
@pytest.mark.parametrize("s0, n_curves", [(4.4, 2), (3.5, 1)])
def test_two_sources_split_above_the_saddle(model, s0, n_curves):
    """Two inverse-square sources at (+-2, 0): the saddle at the origin has S = 4; above it the
    level set is two curves (one around each source), below it one."""
    S = bv.inverse_square(centre=(-2.0, 0.0)) + bv.inverse_square(centre=(2.0, 0.0))
    assert float(S(0.0, 0.0)) == pytest.approx(4.0)
    veh = bv.Vehicle(S, bv.linear(s0=s0), delta=DELTA)
    att = bv.attractor(veh, model)
    assert len(att.curves) == n_curves and all(att.closed)
    ep = np.column_stack([-np.sin(att.headings), np.cos(att.headings)])
    offsets = [0.0] if model == "continuous" else [-DELTA / 2, DELTA / 2]
    for side in offsets:
        p = att.points + side * ep
        assert np.max(np.abs(S(*p.T) - s0)) < 1e-8
    if n_curves == 2:
        centres = sorted(float(c[:, 0].mean()) for c in att.curves)
        assert centres[0] < 0 < centres[1]
    assert att.distance([[0.0, 0.0]])[0] > 0


def test_distance_radial_and_polyline_agree():
    veh = bv.Vehicle(bv.inverse_square(), bv.linear(s0=3.0))
    att = bv.attractor(veh, "continuous", n_points=400)
    xy = np.array([[0.0, 0.0], [3.0, 0.0], [0.5, 0.5]])
    exact = np.abs(np.hypot(*xy.T) - r0_inverse_square(3.0))
    assert np.allclose(att.distance(xy), exact, atol=1e-14)
    poly = bv.attractor(bv.Vehicle(bv.Stimulus.from_expr("4/(1 + 0.25*(x**2 + y**2))"), bv.linear(s0=3.0)),
                        "continuous")
    # the same circle traced as a level set: chord error <= r (1 - cos(pi/n)) ~ 1e-4 at n=200
    assert poly.method in ("symbolic", "level-set")
    assert np.allclose(poly.distance(xy), exact, atol=2e-4)


def test_rest_set_other_zero_and_validation():
    veh = bv.Vehicle(bv.inverse_square(), bv.linear(s0=3.0))
    assert rest_set(veh, "continuous", 2.0).radius == pytest.approx(2.0)
    assert rest_set(veh, "continuous", 5.0).kind == "none"
    with pytest.raises(ValueError, match="`model`"):
        bv.attractor(veh, "three-sensor")
    with pytest.raises(TypeError, match="`vehicle`"):
        bv.attractor("veh")
    with pytest.raises(ValueError, match="`n_points`"):
        bv.attractor(veh, n_points=0)


def test_plot_runs():
    import matplotlib

    matplotlib.use("Agg")
    veh = bv.Vehicle(bv.inverse_square(), bv.linear(s0=3.0))
    ax = bv.attractor(veh).plot()
    assert ax.get_title().startswith("attractor: curve")
    bv.attractor(bv.Vehicle(bv.inverse_square(), bv.linear(s0=5.0))).plot()


# ------------------------------------------------------------------------ against simulation

START_POSES = np.array([[3.0, 0.0, 3.0], [0.0, -4.0, 1.2], [-2.0, 2.5, -0.5], [1.0, 1.0, 0.3],
                        [0.5, -0.2, 2.0], [4.0, 4.0, -2.0]])


@pytest.mark.parametrize("make", [bv.inverse_square, bv.inverse_distance])
@pytest.mark.parametrize("model", ["continuous", "two-sensor"])
def test_long_simulations_end_on_the_predicted_radius(make, model):
    veh = bv.Vehicle(make(), bv.linear(s0=3.0), delta=DELTA, d=0.2)
    att = bv.attractor(veh, model)
    traj = bv.simulate(veh, START_POSES, t_final=150.0, model=model, method="euler")
    final = traj.distance_to()[:, -1]
    assert np.max(np.abs(final - att.radius)) < 1e-3
    assert np.max(att.distance(traj.final[:, :2])) < 1e-3
    # resting facing the source
    th = traj.final[:, 2]
    u = np.column_stack([np.cos(th), np.sin(th)])
    assert np.all(np.sum(u * traj.final[:, :2], axis=1) < 0)


def test_simulation_ends_on_traced_level_set():
    S = bv.inverse_square(centre=(-2.0, 0.0)) + bv.inverse_square(centre=(2.0, 0.0))
    veh = bv.Vehicle(S, bv.linear(s0=4.4), delta=DELTA)
    att = bv.attractor(veh, "two-sensor")
    poses = np.array([[-2.0, 1.5, -1.5], [2.5, -1.0, 2.0], [1.0, 0.8, 0.0]])
    traj = bv.simulate(veh, poses, t_final=150.0, model="two-sensor", method="euler")
    assert np.max(att.distance(traj.final[:, :2])) < 1e-3


def test_unbounded_level_set_is_clipped_not_missed():
    """S = 4 exp(-x^2) does not decay along y: S = 3 is the two lines x = +-sqrt(ln(4/3)), clipped by
    the tracing box (which stops growing when S stops decaying on its boundary)."""
    S = bv.Stimulus.from_expr("4*exp(-x**2)")
    att = bv.attractor(bv.Vehicle(S, bv.linear(s0=3.0)), "continuous")
    assert len(att.curves) == 2 and att.closed == (False, False) and "clipped" in att.reason
    xs = np.sort([c[:, 0].mean() for c in att.curves])
    assert np.allclose(xs, np.array([-1, 1]) * np.sqrt(np.log(4 / 3)), atol=1e-10)


# ------------------------------------------------------------------------ narrow level sets

ELLIPSE = "4/(1 + 0.25*(x**2 + 2*y**2))"


def both_sensors(S, att, delta=DELTA):
    ep = np.column_stack([-np.sin(att.headings), np.cos(att.headings)])
    return S(*(att.points - delta / 2 * ep).T), S(*(att.points + delta / 2 * ep).T)


@pytest.mark.parametrize("s0", [3.99, 3.985, 3.98])
def test_two_sensor_rest_set_of_a_level_set_barely_wider_than_delta(s0):
    """x^2 + 2 y^2 = c, c = (4/s0 - 1)/0.25, is only slightly longer than delta along x. By hand: the
    chord along x through y* has its ends (+-delta/2, y*) on it iff delta^2/4 + 2 y*^2 = c, so
    (0, +-y*, -+pi/2) are rest poses facing the source. They used to be missed (s0 = 3.99) or to
    come with over half the samples dropped."""
    S = bv.Stimulus.from_expr(ELLIPSE)
    veh = bv.Vehicle(S, bv.linear(s0=s0), delta=DELTA, d=0.2)
    att = bv.attractor(veh, "two-sensor")
    assert att.kind == "curve" and att.closed == (True,) and len(att.points) == 200, att.reason
    assert "dropped" not in att.reason
    right, left = both_sensors(S, att)
    assert np.max(np.abs(right - s0)) < 1e-10 and np.max(np.abs(left - s0)) < 1e-10
    ystar = math.sqrt(((4 / s0 - 1) / 0.25 - DELTA**2 / 4) / 2)
    hand = np.array([[0.0, ystar, -np.pi / 2], [0.0, -ystar, np.pi / 2]])
    assert np.max(att.distance(hand[:, :2])) < 2e-5
    near = [int(np.argmin(np.linalg.norm(att.points - p[:2], axis=1))) for p in hand]
    assert np.allclose(att.headings[near], hand[:, 2], atol=0.05)
    # plain simulation: the hand poses and 20 of the reported ones stay put, and a small push comes back
    traj = bv.simulate(veh, np.vstack([hand, att.poses[::10]]), t_final=50.0, model="two-sensor")
    assert np.max(np.abs(traj.final - traj.poses[:, 0])) < 1e-9
    push = 1e-4 if s0 == 3.99 else 2e-3  # at 3.99 the rest set is 0.007 across: so is its basin
    back = bv.simulate(veh, hand + push * np.array([[1.0, 0.5, 1.0], [-1.0, -0.5, -1.0]]), t_final=400.0,
                       model="two-sensor")
    assert np.max(att.distance(back.final[:, :2])) < 5e-5


def test_two_sensor_rest_set_finds_the_chords_across_a_narrow_waist():
    """Two sources at (+-2, 0), s0 = 3.999 just below the saddle value 4: the level set is one
    peanut whose waist is 2 * 0.0447 wide; chords of length delta span it. Every reported pose has
    both sensors on S = s0, the traces close, and each curve is a rest set in simulation."""
    S = bv.inverse_square(centre=(-2.0, 0.0)) + bv.inverse_square(centre=(2.0, 0.0))
    veh = bv.Vehicle(S, bv.linear(s0=3.999), delta=DELTA, d=0.2)
    att = bv.attractor(veh, "two-sensor")
    assert all(att.closed) and len(att.curves) >= 2, att.reason
    right, left = both_sensors(S, att)
    assert max(np.max(np.abs(right - 3.999)), np.max(np.abs(left - 3.999))) < 1e-10
    # a component near the waist (|x| < delta) that the old search from zero turn missed
    assert any(np.max(np.abs(c[:, 0])) < DELTA for c in att.curves)
    traj = bv.simulate(veh, att.poses[::7], t_final=20.0, model="two-sensor")
    assert np.max(np.abs(traj.final - traj.poses[:, 0])) < 1e-9

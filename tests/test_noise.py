"""Noisy sensors: Euler-Maruyama against hand-computed answers, reproducibility, validation.

Known answer used below. Constant stimulus S = c, linear F(s) = k (s0 - s), additive noise of
intensity sigma on each reading. Then v = k (s0 - c) - (k sigma / 2)(n_r + n_l) and
omega = (F(s_r) - F(s_l))/d = -(k sigma / d)(n_r - n_l): the heading is a Brownian motion,
theta(t) = theta0 + sqrt(D) W(t) with D = 2 (k sigma / d)^2, so Var theta(t) = D t, and
Euler-Maruyama reproduces this exactly (a sum of independent Gaussians). Multiplicative noise
multiplies sigma by the reading c. The drift of x is v0 cos theta (v0 = k (s0 - c)); with
E cos theta_k = cos(theta0) exp(-D k dt / 2) the EM mean is, exactly,
E x_n = x0 + v0 dt cos(theta0) sum_{k<n} exp(-D k dt / 2).
"""

import numpy as np
import pytest
from scipy import stats

import bvtheory as bv
from bvtheory.noise import EM_METHOD, draw_increments, sde_coefficients, simulate_noisy

#: Probability mass outside the sampled confidence bands (the seeds are fixed, so the tests are
#: deterministic; the band says how unlucky a correct implementation would have to be).
BAND_ALPHA = 1e-4


def _rbf_vehicle():
    return bv.Vehicle(bv.inverse_square(), bv.RBF(np.linspace(2.0, -0.5, 6), s_max=4.0))


def _constant_vehicle(c=2.0, s0=3.0, k=1.5, d=0.2):
    return bv.Vehicle(bv.Stimulus.from_expr(f"{c} + 0*x"), bv.linear(s0=s0, k=k), delta=0.2, d=d)


POSES = np.array([[3.0, 0.0, 3.0], [0.0, 3.0, -1.6], [-2.0, -2.5, 0.9]])


def test_sigma_zero_is_the_deterministic_euler_bit_for_bit():
    veh = _rbf_vehicle()
    det = bv.simulate(veh, POSES, t_final=5.0)
    for noise in (bv.SensorNoise(0.0), bv.SensorNoise(0.0, multiplicative=True)):
        sto = bv.simulate(veh, POSES, t_final=5.0, noise=noise, seed=3)
        assert sto.method == EM_METHOD
        np.testing.assert_array_equal(sto.poses, det.poses)
        np.testing.assert_array_equal(sto.t, det.t)


def test_same_seed_same_result_different_seeds_differ():
    veh = _rbf_vehicle()
    noise = bv.SensorNoise(0.2)
    a = bv.simulate(veh, POSES, t_final=3.0, noise=noise, seed=7)
    b = bv.simulate(veh, POSES, t_final=3.0, noise=noise, seed=7)
    c = bv.simulate(veh, POSES, t_final=3.0, noise=noise, seed=8)
    assert np.array_equal(a.poses, b.poses)
    assert np.all(np.abs(a.final - c.final).max(axis=1) > 1e-6)
    g1 = bv.simulate(veh, POSES, t_final=3.0, noise=noise, seed=np.random.default_rng(7))
    assert np.array_equal(a.poses, g1.poses)  # a Generator is the same source as its seed


def test_batch_equals_per_pose_with_the_same_increments():
    veh = _rbf_vehicle()
    noise = bv.SensorNoise(0.3, multiplicative=True)
    xi = draw_increments(11, len(POSES), 60)
    batch = simulate_noisy(veh, POSES, 3.0, noise, increments=xi)
    for j, p in enumerate(POSES):
        one = simulate_noisy(veh, p, 3.0, noise, increments=xi[j:j + 1])
        np.testing.assert_array_equal(one.poses, batch.poses[j])
    # the seed path draws exactly these increments
    np.testing.assert_array_equal(simulate_noisy(veh, POSES, 3.0, noise, seed=11).poses, batch.poses)


def test_diffusion_matrix_matches_hand_derivation():
    k, d, sigma, c = 1.5, 0.2, 0.3, 2.0
    veh = _constant_vehicle(c=c, k=k, d=d)
    model = bv.model_of(veh, "two-sensor", noisy=True)
    for noise, scale in ((bv.SensorNoise(sigma), 1.0), (bv.SensorNoise(sigma, multiplicative=True), c)):
        theta = 0.7
        f, g = sde_coefficients(model)([0.3, -0.2, theta], np.concatenate([veh.params, noise.params]))
        v0 = k * (3.0 - c)
        np.testing.assert_allclose(np.asarray(f).ravel(), [v0 * np.cos(theta), v0 * np.sin(theta), 0.0],
                                   atol=1e-15)
        a = k * sigma * scale
        ref = [[-a / 2 * np.cos(theta)] * 2, [-a / 2 * np.sin(theta)] * 2, [-a / d, a / d]]
        np.testing.assert_allclose(np.asarray(g), ref, rtol=1e-14, atol=1e-15)


@pytest.mark.parametrize("multiplicative", [False, True])
def test_heading_variance_is_the_hand_computed_D_t(multiplicative):
    k, d, sigma, c, m, t = 1.5, 0.2, 0.05, 2.0, 4000, 2.0
    veh = _constant_vehicle(c=c, k=k, d=d)
    noise = bv.SensorNoise(sigma, multiplicative=multiplicative)
    theta0 = 0.4
    traj = bv.simulate(veh, np.tile([1.0, -1.0, theta0], (m, 1)), t_final=t, noise=noise, seed=2024)
    D = 2.0 * (k * sigma * (c if multiplicative else 1.0) / d) ** 2
    var = np.var(traj.poses[:, -1, 2], ddof=1)
    lo, hi = (stats.chi2.ppf([BAND_ALPHA / 2, 1 - BAND_ALPHA / 2], m - 1) / (m - 1)) * D * t
    assert lo < var < hi, (var, D * t)
    # the mean of x: exact discrete EM formula (module docstring), within a normal band
    v0 = k * (3.0 - c)
    n = traj.t.size - 1
    dt = traj.dt
    ex = 1.0 + v0 * dt * np.cos(theta0) * np.exp(-D * dt * np.arange(n) / 2).sum()
    xs = traj.poses[:, -1, 0]
    z = stats.norm.ppf(1 - BAND_ALPHA / 2)
    assert abs(xs.mean() - ex) < z * xs.std(ddof=1) / np.sqrt(m)
    # and the noise does something: a wrong sqrt(dt) scaling would miss the band by far
    assert abs(var - D * t) < 0.2 * D * t


def test_euler_maruyama_strong_order_is_about_one_half():
    """Coarse paths driven by the sums of the fine increments converge to the fine path with the
    strong order of EM (1/2 in general; here measured 0.6-0.7)."""
    veh = bv.Vehicle(bv.inverse_square(), bv.linear(s0=3.0))
    m, t, dt_fine = 200, 2.0, 0.05 / 64
    rng = np.random.default_rng(0)
    poses = np.column_stack([rng.uniform(2, 4, m), rng.uniform(-1, 1, m), rng.uniform(2.5, 3.5, m)])
    n_fine = round(t / dt_fine)
    xi = rng.standard_normal((m, n_fine, 2))
    noise = bv.SensorNoise(0.3)
    ref = simulate_noisy(veh, poses, t, noise, dt=dt_fine, increments=xi).final
    errs, dts = [], []
    for r in (64, 32, 16):
        coarse = xi.reshape(m, n_fine // r, r, 2).sum(axis=2) / np.sqrt(r)
        x = simulate_noisy(veh, poses, t, noise, dt=dt_fine * r, increments=coarse).final
        errs.append(np.mean(np.linalg.norm(x - ref, axis=1)))
        dts.append(dt_fine * r)
    slope = np.polyfit(np.log(dts), np.log(errs), 1)[0]
    assert 0.4 < slope < 1.1, (slope, errs)


def test_validation():
    veh = _rbf_vehicle()
    with pytest.raises(ValueError, match="`sigma`"):
        bv.SensorNoise(-0.1)
    with pytest.raises(ValueError, match="`sigma`"):
        bv.SensorNoise(float("nan"))
    with pytest.raises(TypeError, match="`sigma`"):
        bv.SensorNoise(True)
    with pytest.raises(TypeError, match="`multiplicative`"):
        bv.SensorNoise(0.1, multiplicative="yes")
    with pytest.raises(ValueError, match="`seed`"):
        bv.simulate(veh, POSES, 1.0, noise=bv.SensorNoise(0.1))
    with pytest.raises(ValueError, match="`seed`"):
        bv.simulate(veh, POSES, 1.0, seed=1)
    with pytest.raises(ValueError, match="`noise`"):
        bv.simulate(veh, POSES, 1.0, noise=bv.SensorNoise(0.1), seed=1, method="rk4")
    with pytest.raises(ValueError, match="`noise`"):
        bv.simulate(veh, POSES, 1.0, noise=bv.SensorNoise(0.1), seed=1, model="continuous")
    with pytest.raises(TypeError, match="`noise`"):
        bv.simulate(veh, POSES, 1.0, noise=0.1, seed=1)
    with pytest.raises(ValueError, match="`increments`"):
        simulate_noisy(veh, POSES, 1.0, bv.SensorNoise(0.1), increments=np.zeros((3, 5, 2)))


def test_noise_json_round_trip_and_reading_std():
    n = bv.SensorNoise(0.2, multiplicative=True)
    assert bv.SensorNoise.from_dict(n.to_dict()) == n
    with pytest.raises(ValueError, match="unknown"):
        bv.SensorNoise.from_dict({**n.to_dict(), "extra": 1})
    m = bv.SensorNoise.from_reading_std(0.5, dt=0.04)
    assert m.sigma == pytest.approx(0.1) and m.reading_std(0.04) == pytest.approx(0.5)

"""Basin proofs of tables and networks: their enclosures, both engines, the proofs, the messages.

Known answer: a table of F = 3 - s (PCHIP or linear) and a ReLU/identity network equal to 3 - s on
every reading the vehicle meets are the same vehicle as ``bv.linear(s0=3.0)``, so their proved
fractions must equal the analytic connection's to the prover's tolerance.
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest
from helpers import in_process
from test_proof_engine import _close, _engines, _random_boxes, _tiny_box_misses

import bvtheory as bv
from bvtheory.mlp import ACTIVATIONS, MLP
from bvtheory.proofs._connection_enclosures import piece_enclosures
from bvtheory.proofs._reduced_map import map_params, reduced_map
from bvtheory.tabulated import Tabulated

PAPER = dict(delta=0.2, d=0.05)
S = np.linspace(0.0, 5.0, 41)


def _relu_net() -> MLP:
    """relu(100 - s) - 97 = 3 - s for every s <= 100 (the kink far beyond S(source) = 4)."""
    return MLP([{"weights": [[-1.0]], "bias": [100.0], "activation": "relu"},
                {"weights": [[1.0]], "bias": [-97.0], "activation": "identity"}])


def _random_net(act: str, seed: int = 0, width: int = 6) -> MLP:
    rng = np.random.default_rng(seed)
    return MLP([{"weights": rng.normal(size=(width, 1)).tolist(), "bias": rng.normal(size=width).tolist(),
                 "activation": act},
                {"weights": rng.normal(size=(width, width)).tolist(), "bias": rng.normal(size=width).tolist(),
                 "activation": act},
                {"weights": rng.normal(size=(1, width)).tolist(), "bias": [0.3], "activation": "identity"}])


def _tanh_3s() -> MLP:
    """A small tanh network with F(3) close to 0 and F' < 0 (a rest circle)."""
    return MLP([{"weights": [[-0.3], [0.2]], "bias": [0.9, 0.1], "activation": "tanh"},
                {"weights": [[3.0, -1.0]], "bias": [0.2], "activation": "identity"}])


CONNECTIONS = {
    "pchip": lambda: Tabulated(S, 3.0 - S),
    "linear-table": lambda: Tabulated(S, 3.0 - S, kind="linear"),
    "relu": _relu_net,
    "tanh": _tanh_3s,
}


def _veh(name: str) -> bv.Vehicle:
    return bv.Vehicle(bv.inverse_square(), CONNECTIONS[name](), **PAPER)


# ------------------------------------------------------------------ the enclosures


def _hermite_exact(T: Tabulated, x: Fraction, order: int) -> Fraction:
    """The exact Hermite (or linear) interpolant of the samples at x, in rationals."""
    s = [Fraction(float(v)) for v in T.s]
    f = [Fraction(float(v)) for v in T.values]
    k = max(i for i in range(len(s) - 1) if s[i] <= x)
    h = s[k + 1] - s[k]
    m = (f[k + 1] - f[k]) / h
    if T.interpolation == "linear":
        c = [f[k], m, Fraction(0), Fraction(0)]
    else:
        d0, d1 = Fraction(float(T.slopes[k])), Fraction(float(T.slopes[k + 1]))
        c = [f[k], d0, (3 * m - 2 * d0 - d1) / h, (d0 + d1 - 2 * m) / h**2]
    t = x - s[k]
    return [c[0] + t * (c[1] + t * (c[2] + t * c[3])), c[1] + t * (2 * c[2] + 3 * c[3] * t),
            2 * c[2] + 6 * c[3] * t][order]


@pytest.mark.parametrize("kind", ["pchip", "linear"])
def test_table_pieces_enclose_the_exact_interpolant(kind):
    rng = np.random.default_rng(3)
    s = np.sort(rng.uniform(0.0, 5.0, 12))
    T = Tabulated(s, np.sin(2 * s) + s, kind=kind)
    a = rng.uniform(s[0], s[-1], 300)
    w = rng.choice([0.0, 1e-9, 1e-4, 0.05, 1.0], 300)
    b = np.minimum(a + w, s[-1])
    order_ = np.argsort(a)
    a, b = a[order_], np.maximum(b[order_], a[order_])
    for order in range(3):
        lo, hi = piece_enclosures(T, a, b, order)
        for i in range(0, 300, 3):
            x = Fraction(float(a[i])) + Fraction(rng.uniform()) * (Fraction(float(b[i])) - Fraction(float(a[i])))
            v = _hermite_exact(T, x, order)
            if kind == "linear" and order == 2 and not np.isfinite(lo[i]):
                continue   # a piece holding a kink: F'' unknown (a Dirac mass)
            assert Fraction(float(lo[i])) <= v <= Fraction(float(hi[i])), (order, a[i], b[i])
    # outside the table: unknown, never a claim
    lo, hi = piece_enclosures(T, np.array([s[0] - 0.1, s[-1] - 0.1]), np.array([s[0] + 0.1, s[-1] + 0.1]), 0)
    assert np.isnan(lo).all() and np.isnan(hi).all()


def test_table_of_3_minus_s_is_enclosed_tightly():
    T = Tabulated(S, 3.0 - S)
    lo, hi = piece_enclosures(T, np.array([1.0, 2.5]), np.array([1.25, 2.5]), 0)
    assert lo[0] <= 1.75 and hi[0] >= 2.0 and hi[0] - lo[0] < 0.25 + 1e-12
    assert lo[1] <= 0.5 <= hi[1] and hi[1] - lo[1] < 1e-14
    d_lo, d_hi = piece_enclosures(T, np.array([0.0]), np.array([5.0]), 1)
    assert d_lo[0] <= -1.0 <= d_hi[0] and d_hi[0] - d_lo[0] < 1e-12


@pytest.mark.parametrize("act", sorted(ACTIVATIONS))
def test_network_batch_enclosures_contain_the_network(act):
    F = _random_net(act, seed=7)
    rng = np.random.default_rng(11)
    a = rng.uniform(-2.0, 6.0, 2000)
    b = a + rng.choice([0.0, 1e-9, 1e-5, 1e-2, 0.5], 2000) * rng.uniform(size=2000)
    out = F.enclose_batch(a, b)
    for _ in range(3):
        x = a + rng.uniform(size=a.size) * (b - a)
        for order in range(3):
            v = F._np[order](x)
            lo, hi = out[2 * order], out[2 * order + 1]
            slack = 1e-12 * (1 + np.abs(v))   # the float forward pass itself rounds
            ok = np.isnan(lo) | ((lo - slack <= v) & (v <= hi + slack))
            assert ok.all(), (act, order, np.flatnonzero(~ok)[:5])
    # the batch's F and F' agree with the connection's own enclose (used by (i) and (iii)) in width
    lo1, hi1, _, _ = F.enclose(float(a[0]), float(b[0]), 1)
    assert out[2][0] <= hi1 and out[3][0] >= lo1


def test_relu_curvature_is_unknown_at_a_kink():
    F = MLP([{"weights": [[1.0]], "bias": [-2.0], "activation": "relu"},
             {"weights": [[1.0]], "bias": [0.0], "activation": "identity"}])
    out = F.enclose_batch(np.array([1.0, 1.9, 2.5]), np.array([1.5, 2.1, 3.0]))
    for i in (0, 2):   # away from the kink: F'' = 0 up to the absolute rounding widening
        assert -1e-290 < out[4][i] <= 0.0 <= out[5][i] < 1e-290
    assert not np.isfinite(out[4][1]) or np.isnan(out[4][1])


# ------------------------------------------------------------------ both engines


@pytest.mark.parametrize("name", sorted(CONNECTIONS))
def test_compiled_and_numpy_images_agree_and_enclose_the_float_map(name):
    veh = _veh(name)
    c, npy = _engines(veh)
    rng = np.random.default_rng(1)
    lo, hi = _random_boxes(rng, 1500)
    got_c, got_n = c.image_jac(lo, hi), npy.image_jac(lo, hi)
    for x, y in zip(got_c, got_n):
        assert np.all(_close(x, y))
    ilo, ihi, jlo, jhi, cut = got_c
    f, p = reduced_map(veh), map_params(veh, 0.05)
    t = 1e-12   # the float map evaluates the table's rounded coefficients
    for _ in range(3):
        z = lo + rng.uniform(size=lo.shape) * (hi - lo)
        v = f(z, p)
        v[:, 1] = np.where(cut, v[:, 1] + 2 * math.pi * np.round((0.5 * (ilo[:, 1] + ihi[:, 1]) - v[:, 1])
                                                                  / (2 * math.pi)), v[:, 1])
        with np.errstate(invalid="ignore"):
            inside = ((ilo - t <= v) & (v <= ihi + t)) | ~np.isfinite(ilo) | ~np.isfinite(ihi) | np.isnan(v)
            J = f.jac(z, p)
            jin = (jlo - t <= J) & (J <= jhi + t) | np.isnan(J) | ~np.isfinite(jlo) | ~np.isfinite(jhi)
        assert np.all(inside) and np.all(jin[~cut])
    # the enclosures are finite (the proof can use them) on most boxes of moderate width
    assert np.isfinite(ilo).mean() > 0.9


@pytest.mark.parametrize("name", ["pchip", "tanh"])
def test_tiny_boxes_of_tables_and_networks_contain_the_float_orbit(name):
    assert _tiny_box_misses(_veh(name), 0.05, n=800) == 0


# ------------------------------------------------------------------ the proofs


@pytest.fixture(scope="module")
def analytic():
    return bv.prove_basin(bv.Vehicle(bv.inverse_square(), bv.linear(s0=3.0), **PAPER))


@pytest.mark.parametrize("name", ["pchip", "linear-table", "relu"])
def test_a_table_or_network_of_3_minus_s_proves_what_linear_proves(name, analytic):
    pr = bv.prove_basin(_veh(name))
    assert pr.target is not None
    assert abs(pr.reach - analytic.reach) <= 0.01 and pr.leave == analytic.leave
    assert pr.reach >= 0.98


def _simulated(proof, n, seed):
    veh = proof.vehicle
    p0 = bv.sample_start_poses(seed, n, source=veh.stimulus.source)
    lab = proof.classify(p0)
    traj = bv.simulate(veh, p0, 150.0, method="euler", dt=0.05, on_nonfinite="flag")
    r = np.hypot(traj.poses[..., 0] - veh.stimulus.source[0], traj.poses[..., 1] - veh.stimulus.source[1])
    rest = np.abs(r[:, -1] - bv.attractor(veh).radius) < 1e-3
    return lab, rest, np.any(r > proof.r_max, axis=1)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["pchip", "tanh"])
def test_proved_reach_of_tables_and_networks_against_simulation(name):
    pr = bv.prove_basin(_veh(name))
    lab, rest, beyond = _simulated(pr, 1500, seed=4)
    reach = lab == "reach"
    assert reach.sum() > 1000
    assert np.all(rest[reach]) and not np.any(beyond[reach])
    assert np.all(beyond[lab == "leave"])


# ------------------------------------------------------------------ files, commands, messages


def _files(tmp_path):
    T = Tabulated(S, 3.0 - S)
    paths = {"csv": T.save_csv(tmp_path / "lin.csv")}
    np.save(tmp_path / "lin.npy", np.column_stack([S, 3.0 - S]))
    paths["npy"] = tmp_path / "lin.npy"
    net = _relu_net()
    paths["json"] = net.save(tmp_path / "net.json")
    paths["npz"] = net.save_npz(tmp_path / "net.npz")
    return paths


def _cli(*argv):
    from bvtheory.cli import main

    return in_process(main, *argv)


@pytest.mark.slow
def test_prove_basin_check_and_verify_on_every_file_kind(tmp_path, analytic):
    import json

    for kind, path in _files(tmp_path).items():
        cert = tmp_path / f"{kind}.cert.json"
        run = _cli("prove-basin", "--connection", str(path), "--certificate", str(cert), "--json")
        assert run.returncode == 0, (kind, run.stderr)
        out = json.loads(run.stdout)
        assert abs(out["fractions"]["reach"] - analytic.reach) <= 0.01, kind
        run = _cli("check", "--connection", str(path))
        text = run.stdout + run.stderr
        assert "Piecewise(" not in text and "mlp_" not in text, kind
        assert "basin                PASS  proved" in text, kind
        run = _cli("verify-certificate", str(cert), "--sample", "20")
        assert run.returncode == 3 and "INVALID" not in run.stdout + run.stderr, (kind, run.stdout)


def test_prove_basin_of_a_table_in_one_command(tmp_path, analytic):
    path = _files(tmp_path)["csv"]
    run = _cli("prove-basin", "--connection", str(path), "--resolution", "16")
    assert run.returncode == 0 and "Piecewise(" not in run.stdout + run.stderr
    assert "proved: reach 0.99" in run.stdout


def test_an_expression_the_backend_cannot_evaluate_is_one_line():
    import sympy as sp

    from bvtheory.proofs import _numpy_intervals as iv

    s = sp.Symbol("s")
    e = sp.Piecewise((3 - s, s < 1), (2 * s, True))
    with pytest.raises(ValueError) as info:
        iv.compile([e], [s])
    msg = str(info.value)
    assert "Piecewise(" not in msg and "\n" not in msg and "piecewise" in msg


# ------------------------------------------------------------------ certificates


def _cert(tmp_path, name):
    pr = bv.prove_basin(_veh(name))
    return pr, pr.save(tmp_path / f"{name}.json")


def test_the_checker_s_own_ball_evaluators_enclose_tables_and_networks():
    import flint

    from bvtheory.certificates._own_connections import own_programs

    rng = np.random.default_rng(5)
    for F in (Tabulated(np.sort(rng.uniform(0, 5, 9)), rng.normal(size=9)),
              Tabulated(np.sort(rng.uniform(0, 5, 9)), rng.normal(size=9), kind="linear"),
              _random_net("tanh", 2), _random_net("sigmoid", 3), _random_net("softplus", 4), _random_net("relu", 5)):
        progs = own_programs(F.to_dict())
        lo, hi = (F.domain if isinstance(F, Tabulated) else (-1.0, 5.0))
        for _ in range(60):
            a = rng.uniform(lo, hi)
            b = min(a + rng.choice([0.0, 1e-6, 0.1]), hi)
            ball = flint.arb.union(flint.arb(a), flint.arb(b)) if b > a else flint.arb(a)
            x = a + rng.uniform() * (b - a)
            for k in range(3):
                (e,) = progs[k]([ball])
                if not e.is_finite():
                    continue
                v = float(F._np[k](x))
                slack = 1e-12 * (1 + abs(v))   # the float evaluation rounds (and uses rounded coefficients)
                assert float(e.lower()) - slack <= v <= float(e.upper()) + slack, (F.kind, k, a, b)


@pytest.mark.slow
def test_table_and_network_certificates_pass_a_sampled_check(tmp_path):
    from bvtheory.certificates import verify_certificate

    for name in ("pchip", "tanh"):
        _, path = _cert(tmp_path, name)
        res = verify_certificate(path, sample=30)
        assert res.verdict == "sampled" and not res.failures, (name, res.failures)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["pchip", "relu"])
def test_table_and_network_certificates_verify_valid(tmp_path, name):
    from bvtheory.certificates import verify_certificate

    _, path = _cert(tmp_path, name)
    res = verify_certificate(path)
    assert res.verdict == "valid", res.failures


def _forged(tmp_path, path, edit):
    import json

    from bvtheory.certificates import _format_v2 as F

    meta = json.loads(path.read_text())
    with np.load(path.with_suffix(".npz")) as z:
        arrays = {k: z[k].copy() for k in z.files}
    edit(meta["vehicle"]["connection"])
    body = {k: v for k, v in meta.items() if k not in ("format", "version", "hypotheses", "arrays", "sha256")}
    return F.write_certificate(tmp_path / "forged.json", body, arrays)   # digests recomputed: a forger


@pytest.mark.slow
def test_a_forged_weight_or_sample_is_caught(tmp_path):
    from bvtheory.certificates import verify_certificate

    _, path = _cert(tmp_path, "relu")

    def weight(c):
        c["layers"][1]["bias"] = [-97.05]     # F = 2.95 - s: the rest circle moves

    res = verify_certificate(_forged(tmp_path, path, weight), sample=200)
    assert res.verdict == "invalid" and {f["check"] for f in res.failures} - {"digests"}

    _, path = _cert(tmp_path, "pchip")

    def sample(c):
        c["F"] = [v + 0.05 for v in c["F"]]   # F = 3.05 - s

    res = verify_certificate(_forged(tmp_path, path, sample), sample=200)
    assert res.verdict == "invalid" and {f["check"] for f in res.failures} - {"digests"}


def test_the_pose_target_checker_s_table_encloses_a_table():
    import flint

    from bvtheory.certificates._connection_table import ConnectionTable

    T = Tabulated(S, np.sin(S) + 3.0 - S)
    tab = ConnectionTable(T, 4.0)
    rng = np.random.default_rng(9)
    for _ in range(40):
        a = rng.uniform(0.0, 4.0)
        b = a + rng.choice([0.0, 1e-3, 0.2])
        x = a + rng.uniform() * (b - a)
        ball = flint.arb.union(flint.arb(a), flint.arb(b)) if b > a else flint.arb(a)
        for e, v in ((tab.value(ball), float(T(x))), (tab.derivative(ball), float(T.derivative(x)))):
            assert e.is_finite() and float(e.lower()) - 1e-12 <= v <= float(e.upper()) + 1e-12

"""bv.MLP: forward passes against hand formulas and PyTorch, interval bounds against dense grids,
proofs of (i)/(iii) passing and failing, the state_dict format, the same verdict as a table."""

import json
from pathlib import Path

import numpy as np
import pytest
from helpers import assert_simulates_like

import bvtheory as bv
from bvtheory.intervals import prove_sign
from bvtheory.mlp import ACTIVATIONS, MLP

S = bv.inverse_square()
DATA = Path(__file__).resolve().parent / "data"
N_DENSE = 100_000
SIGMOID = {"tanh": np.tanh, "sigmoid": lambda z: 1 / (1 + np.exp(-z)), "relu": lambda z: np.maximum(z, 0),
           "softplus": lambda z: np.log1p(np.exp(z)), "identity": lambda z: z}


def random_net(rng, act, widths=(1, 8, 6, 1), scale=1.0):
    layers = []
    for i, (n_in, n_out) in enumerate(zip(widths[:-1], widths[1:])):
        last = i == len(widths) - 2
        layers.append({"weights": (scale * rng.normal(size=(n_out, n_in))).tolist(),
                       "bias": rng.normal(size=n_out).tolist(), "activation": "identity" if last else act})
    return MLP(layers)


def by_hand(net_dict, s):
    h = np.asarray(s, float)[None, :]
    for layer in net_dict["layers"]:
        h = SIGMOID[layer["activation"]](np.array(layer["weights"]) @ h + np.array(layer["bias"])[:, None])
    return h[0]


@pytest.mark.parametrize("act", sorted(ACTIVATIONS))
def test_forward_pass_and_derivatives(act):
    rng = np.random.default_rng(0)
    F = random_net(rng, act)
    s = np.linspace(-1.0, 5.0, 61) + 1e-3          # off relu's kinks
    np.testing.assert_allclose(F(s), by_hand(F.to_dict(), s), rtol=1e-13, atol=1e-13)
    h = 1e-6
    fd = (by_hand(F.to_dict(), s + h) - by_hand(F.to_dict(), s - h)) / (2 * h)
    np.testing.assert_allclose(F.derivative(s), fd, rtol=1e-6, atol=1e-7)
    fd2 = (F.derivative(s + h) - F.derivative(s - h)) / (2 * h)
    np.testing.assert_allclose(F.derivative(s, 2), fd2, rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("act", sorted(ACTIVATIONS))
def test_casadi_form_and_its_derivatives(act):
    import casadi as ca

    from bvtheory.connection import S_SYM
    from bvtheory.expressions import to_casadi

    F = random_net(np.random.default_rng(1), act)
    x = ca.SX.sym("s")
    f = ca.Function("f", [x], [F.casadi(x), ca.jacobian(F.casadi(x), x),
                               to_casadi(F.expr.diff(S_SYM, 2), {S_SYM: x})])
    for s in (-0.7, 0.31, 2.2, 3.9):
        v, d, d2 = (float(o) for o in f(s))
        assert v == pytest.approx(float(F(s)), abs=1e-13)
        assert d == pytest.approx(float(F.derivative(s)), abs=1e-12)
        assert d2 == pytest.approx(float(F.derivative(s, 2)), abs=1e-11)


@pytest.mark.parametrize("act", sorted(ACTIVATIONS))
def test_interval_bounds_contain_dense_grids_and_tiny_boxes(act):
    rng = np.random.default_rng(2)
    for _ in range(4):
        F = random_net(rng, act, scale=1.5)
        a, b = np.sort(rng.uniform(-1, 5, 2))
        g = np.linspace(a, b, 20_001)
        for d, vals in ((0, F(g)), (1, F.derivative(g))):
            lo, hi, _, _ = F.enclose(float(a), float(b), d)
            assert lo <= vals.min() and vals.max() <= hi
        for x in rng.uniform(-1, 5, 200):
            for d, v in ((0, F(x)), (1, F.derivative(x))):
                lo, hi, _, _ = F.enclose(float(x), float(x) + 1e-9, d)
                assert lo <= v <= hi
                assert hi - lo < 1e-6                   # tight on a tiny box


def _monotone_net(hidden=64, seed=0):
    """A 1-64-64-1 tanh net that is decreasing by construction (positive inner weights, negative
    output weights), shifted to cross zero at s = 3.5."""
    rng = np.random.default_rng(seed)
    W1, b1 = rng.uniform(0.2, 1.0, (hidden, 1)), rng.uniform(-2, 2, hidden)
    W2, b2 = rng.uniform(0, 1, (hidden, hidden)) / hidden, rng.normal(0, 0.1, hidden)
    W3 = -rng.uniform(0.5, 1.5, (1, hidden)) / np.sqrt(hidden)

    def net(b3):
        return MLP([{"weights": W1, "bias": b1, "activation": "tanh"},
                    {"weights": W2, "bias": b2, "activation": "tanh"},
                    {"weights": W3, "bias": [b3], "activation": "identity"}])

    return net(-float(net(0.0)(3.5)))


def test_a_2x64_network_passes_by_proof_and_on_a_dense_grid():
    F = _monotone_net()
    assert F.n_weights == 4353
    rep = bv.check(bv.Vehicle(S, F), basin_samples=0)
    assert rep.passed, rep.reasons
    assert "interval bound propagation" in rep.conditions["monotonicity"]["certificate"]["method"]
    g = np.linspace(rep.s_lo, rep.s0, N_DENSE)
    assert F(g[:-1]).min() > 0 and F.derivative(g).max() < 0
    assert rep.conditions["monotonicity"]["margin"] >= F.derivative(g).max()   # a sound bound


def _relu_net():
    """relu net, by hand: F = -1 + 2 relu(s) - 3 relu(s - 1.5): rises from F(s_lo) < 0 to 2 at
    s = 1.5, then falls through zero at 3.5."""
    return MLP([{"weights": [[1.0], [1.0]], "bias": [0.0, -1.5], "activation": "relu"},
                {"weights": [[2.0, -3.0]], "bias": [-1.0], "activation": "identity"}])


def test_relu_net_fails_positivity_and_monotonicity_with_real_counterexamples():
    F = _relu_net()
    assert float(F(3.5)) == 0.0 and float(F(1.5)) == 2.0
    rep = bv.check(bv.Vehicle(S, F), basin_samples=0)
    pos, mono = rep.conditions["positivity"], rep.conditions["monotonicity"]
    assert rep.s0 == pytest.approx(3.5) and not pos["passed"] and not mono["passed"]
    assert F(pos["counterexample"]) <= 0 and pos["counterexample_value"][1] <= 0
    assert F.derivative(mono["counterexample"]) >= 0 and mono["counterexample_value"][0] >= 0
    g = np.linspace(rep.s_lo, rep.s0, N_DENSE)
    assert F(g).min() < 0 and F.derivative(g).max() > 0       # the dense grid agrees


def test_relu_kink_is_handled_soundly():
    """At relu's kink the derivative interval spans both one-sided slopes."""
    F = _relu_net()
    lo, hi, _, _ = F.enclose(1.5, 1.5, 1)
    assert lo <= -1.0 and hi >= 2.0
    p = prove_sign(F, 1.6, 3.4, sign=-1, derivative=1)
    assert p.proved and p.margin == pytest.approx(-1.0, abs=1e-12)


def test_tanh_bump_fails_monotonicity_only():
    """F = c - 10 tanh(0.1 s) + 0.3 tanh(10 (s - 2)) (about c - s plus a step): decreasing except
    around s = 2, where F' ~ -1 + 3; c puts the zero at s = 3.5."""
    c = 10 * np.tanh(0.35) - 0.3 * np.tanh(15.0)
    F = MLP([{"weights": [[0.1], [10.0]], "bias": [0.0, -20.0], "activation": "tanh"},
             {"weights": [[-10.0, 0.3]], "bias": [c], "activation": "identity"}])
    rep = bv.check(bv.Vehicle(S, F), basin_samples=0)
    mono = rep.conditions["monotonicity"]
    assert rep.conditions["positivity"]["passed"] and not mono["passed"]
    x = mono["counterexample"]
    assert abs(x - 2.0) < 0.3 and F.derivative(x) > 0
    assert F.derivative(np.linspace(rep.s_lo, rep.s0, N_DENSE)).max() > 0


def test_simulate_and_gradient_through_the_network():
    """A 1-1 identity 'network' F = 3.5 - s simulates exactly like bv.linear(3.5); the exact
    Jacobian of a step of a tanh net matches finite differences."""
    import casadi as ca

    from bvtheory.model import model_of
    from bvtheory.steps import plain_step

    lin = MLP([{"weights": [[-1.0]], "bias": [3.5], "activation": "identity"}])
    assert_simulates_like(lin, bv.linear(3.5), S, atol=1e-12)
    veh = bv.Vehicle(S, random_net(np.random.default_rng(3), "tanh"))
    step = plain_step(model_of(veh), "euler", 0.05).fn
    z = ca.SX.sym("z", 3)
    J = ca.Function("J", [z], [ca.jacobian(step(z, veh.params), z)])
    z0, h = np.array([1.3, 0.7, 2.0]), 1e-6
    fd = np.column_stack([(np.asarray(step(z0 + h * e, veh.params)) - np.asarray(step(z0 - h * e, veh.params)))
                          .ravel() / (2 * h) for e in np.eye(3)])
    np.testing.assert_allclose(np.asarray(J(z0)), fd, rtol=1e-6, atol=1e-8)


# ------------------------------------------------------------------------ files and PyTorch


def test_json_round_trip_and_layout(tmp_path):
    F = random_net(np.random.default_rng(4), "softplus")
    G = bv.load_connection(F.save(tmp_path / "F.json"))
    assert G == F and isinstance(G, MLP)
    d = json.loads((tmp_path / "F.json").read_text())
    assert d["type"] == "mlp" and [np.shape(L["weights"]) for L in d["layers"]] == [(8, 1), (6, 8), (1, 6)]
    assert bv.Connection.from_dict(d) == F
    F.save_npz(tmp_path / "F.npz")
    assert bv.load_connection(tmp_path / "F.npz") == F
    import pickle

    assert pickle.loads(pickle.dumps(F)) == F


def test_pytorch_fixture_forward_pass_equals_torchs():
    ref = json.loads((DATA / "mlp_reference.json").read_text())
    for name in ("mlp_pass", "mlp_fail"):
        F = bv.load_connection(DATA / f"{name}.npz")
        assert isinstance(F, MLP) and F.shape == (1, 16, 16, 1)
        assert [a for _, _, a in F.layers] == ["tanh", "tanh", "identity"]   # mlp_fail: the default
        np.testing.assert_allclose(F(ref["s"]), ref[name]["F"], rtol=0, atol=1e-14)
        np.testing.assert_allclose(F.derivative(ref["s"]), ref[name]["dF"], rtol=0, atol=1e-14)


def _verdicts(rep):
    return rep.passed, {k: c["passed"] for k, c in rep.conditions.items()}


@pytest.mark.parametrize("name, passed", [("mlp_pass", True), ("mlp_fail", False)])
def test_pytorch_net_and_its_table_get_the_same_verdict(name, passed):
    F = bv.load_connection(DATA / f"{name}.npz")
    T = bv.Tabulated.sample(F, np.linspace(0.0, 4.0, 401))
    a = bv.check(bv.Vehicle(S, F), basin_samples=0)
    b = bv.check(bv.Vehicle(S, T), basin_samples=0)
    assert _verdicts(a) == _verdicts(b)
    assert a.passed is passed
    if not passed:
        assert not a.conditions["monotonicity"]["passed"]
        x = a.conditions["monotonicity"]["counterexample"]
        assert F.derivative(x) > 0 and abs(x - 2.09) < 0.4       # the target's F' > 0 near 2 pi / 3


@pytest.mark.slow
def test_a_net_trained_here_with_torch(tmp_path):
    torch = pytest.importorskip("torch")
    torch.manual_seed(0)
    net = torch.nn.Sequential(torch.nn.Linear(1, 8), torch.nn.Tanh(), torch.nn.Linear(8, 1)).double()
    s = torch.linspace(0.0, 4.5, 64, dtype=torch.float64).reshape(-1, 1)
    opt = torch.optim.Adam(net.parameters(), lr=3e-2)
    for _ in range(400):
        opt.zero_grad()
        loss = ((net(s) - (3.4 - s)) ** 2).mean()
        loss.backward()
        opt.step()
    np.savez(tmp_path / "net.npz", **{k: v.detach().numpy() for k, v in net.state_dict().items()})
    F = bv.load_connection(tmp_path / "net.npz")
    x = torch.tensor([[0.5], [3.0]], dtype=torch.float64)
    np.testing.assert_allclose(F([0.5, 3.0]), net(x).detach().numpy().ravel(), rtol=0, atol=1e-14)
    T = bv.Tabulated.sample(F, np.linspace(0.0, 4.0, 401))
    assert _verdicts(bv.check(bv.Vehicle(S, F), basin_samples=0)) == \
        _verdicts(bv.check(bv.Vehicle(S, T), basin_samples=0))


@pytest.mark.parametrize("layers, match", [
    ([], "non-empty list"),
    ([{"weights": [[1.0, 2.0]], "bias": [0.0], "activation": "identity"}], "in = 1"),
    ([{"weights": [[1.0], [2.0]], "bias": [0.0, 0.0], "activation": "identity"}], "out = 1"),
    ([{"weights": [[1.0], [2.0]], "bias": [0.0], "activation": "identity"}], "'bias' must have shape"),
    ([{"weights": [[1.0]], "bias": [0.0], "activation": "gelu"}], "unknown activation 'gelu'"),
    ([{"weights": [[float("nan")]], "bias": [0.0], "activation": "identity"}], "'weights' must be finite"),
    ([{"weights": [[1.0], [1.0]], "bias": [0.0, 0.0], "activation": "tanh"},
      {"weights": [[1.0, 1.0, 1.0]], "bias": [0.0], "activation": "identity"}],
     "in = 3 columns but layer 0 has out = 2"),
    ([{"weights": [1.0], "bias": [0.0], "activation": "identity"}], "2-D array"),
    ([{"weights": [[1.0]]}], "missing field"),
])
def test_bad_networks(layers, match):
    with pytest.raises(ValueError, match=match):
        MLP(layers)


def test_bad_state_dicts(tmp_path):
    with pytest.raises(ValueError, match="'<prefix><index>.weight'"):
        MLP.from_state_dict({"0.weight": np.ones((1, 1)), "0.bias": np.zeros(1), "junk": np.zeros(1)})
    with pytest.raises(ValueError, match="needs both"):
        MLP.from_state_dict({"0.weight": np.ones((1, 1))})
    with pytest.raises(ValueError, match="2 Linear layers but 1 activations"):
        MLP.from_state_dict({"0.weight": np.ones((2, 1)), "0.bias": np.zeros(2), "2.weight": np.ones((1, 2)),
                             "2.bias": np.zeros(1), "activations": np.array(["tanh"])})
    F = MLP.from_state_dict({"net.0.weight": np.ones((2, 1)), "net.0.bias": np.zeros(2),
                             "net.2.weight": np.ones((1, 2)), "net.2.bias": np.zeros(1)})
    assert [a for _, _, a in F.layers] == ["tanh", "identity"]


def test_trainable_network_exact_return_gradient_matches_central_differences():
    """With trainable=True the weights are parameters: learn.returns' exact gradient of the
    return (reverse mode through the network's CasADi call) equals central differences, and the
    roll-outs equal the fixed network's."""
    from learn.returns import return_function, return_gradient_function

    layers = [{"weights": [[-1.0], [0.5]], "bias": [3.5, 0.0], "activation": "tanh"},
              {"weights": [[1.0, 1.0]], "bias": [0.0], "activation": "identity"}]
    F, G = MLP(layers, trainable=True), MLP(layers)
    assert F.n_params == 7 and G.n_params == 0 and F.with_params(F.params) == F
    assert bv.Connection.from_dict(F.to_dict()) == F and F.to_dict()["trainable"] is True
    P = np.array([[3.0, 0.0, 3.1], [0.0, 3.0, -1.6]])
    np.testing.assert_array_equal(bv.simulate(bv.Vehicle(S, F), P, t_final=3.0).poses,
                                  bv.simulate(bv.Vehicle(S, G), P, t_final=3.0).poses)
    f = return_function(bv.Vehicle(S, F), 1, t_final=1.0, dt=0.05, n_poses=2, n_weights=1)
    g = return_gradient_function(bv.Vehicle(S, F), 1, t_final=1.0, dt=0.05, n_poses=2)
    _, dR = g(F.params, P.T, 0.2, 0.05)
    h = 1e-6
    fd = [(float(np.asarray(f((F.params + h * e).reshape(-1, 1), P.T, 0.2, 0.05)).ravel()[0])
           - float(np.asarray(f((F.params - h * e).reshape(-1, 1), P.T, 0.2, 0.05)).ravel()[0])) / (2 * h)
          for e in np.eye(F.n_params)]
    np.testing.assert_allclose(np.asarray(dR).ravel(), fd, rtol=1e-6, atol=1e-8)
    with pytest.raises(NotImplementedError, match="trainable=True"):
        G.with_params(F.params)

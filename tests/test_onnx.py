"""Policies from ONNX (built with onnx.helper), checked against onnxruntime; the SB3 user's path."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

import bvtheory as bv
from bvtheory.network import NetworkPolicy, read_onnx

onnx = pytest.importorskip("onnx")
from onnx import TensorProto, helper, numpy_helper  # noqa: E402

S = bv.inverse_square()


def _save(path, nodes, inits, dtype=TensorProto.FLOAT, out="act", outputs=None):
    X = helper.make_tensor_value_info("obs", dtype, [None, 2])
    outs = outputs or [helper.make_tensor_value_info(out, dtype, [None, 2])]
    graph = helper.make_graph(nodes, "policy", [X], outs, inits)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    onnx.checker.check_model(model)
    onnx.save(model, str(path))
    return path


def _linear_onnx(path, dtype=np.float32):
    """A Gemm with v_L = 3 - S_L, v_R = 3 - S_R: vehicle 3a with F = 3 - s."""
    t = TensorProto.FLOAT if dtype == np.float32 else TensorProto.DOUBLE
    inits = [numpy_helper.from_array(np.array([[-1, 0], [0, -1]], dtype), "W"),
             numpy_helper.from_array(np.array([3, 3], dtype), "b")]
    return _save(path, [helper.make_node("Gemm", ["obs", "W", "b"], ["act"], name="linear", transB=1)], inits, t)


def _random_onnx(path, rng, hidden=16, dtype=np.float64):
    """2-16-2: MatMul + Add, Split, Tanh on one half, Clip and Relu on the other, Concat, a sigmoid gate (Mul)."""
    t = TensorProto.FLOAT if dtype == np.float32 else TensorProto.DOUBLE
    W1, b1 = rng.normal(0, 1, (2, hidden)).astype(dtype), rng.normal(0, 1, hidden).astype(dtype)
    W2, b2 = rng.normal(0, 0.5, (hidden, 2)).astype(dtype), rng.normal(0, 0.5, 2).astype(dtype)
    inits = [numpy_helper.from_array(W1, "W1"), numpy_helper.from_array(b1, "b1"),
             numpy_helper.from_array(W2, "W2"), numpy_helper.from_array(b2, "b2"),
             numpy_helper.from_array(np.array([hidden // 2, hidden - hidden // 2], np.int64), "split"),
             numpy_helper.from_array(np.array(-0.5, dtype), "lo"), numpy_helper.from_array(np.array(0.7, dtype), "hi")]
    nodes = [helper.make_node("MatMul", ["obs", "W1"], ["z"], name="mm1"),
             helper.make_node("Add", ["z", "b1"], ["za"], name="add1"),
             helper.make_node("Split", ["za", "split"], ["p", "q"], name="split", axis=1),
             helper.make_node("Tanh", ["p"], ["tp"], name="tanh"),
             # Clip before Relu: onnxruntime's Relu-Clip fusion refuses double bounds
             helper.make_node("Clip", ["q", "lo", "hi"], ["rq"], name="clip"),
             helper.make_node("Relu", ["rq"], ["cq"], name="relu"),
             helper.make_node("Concat", ["tp", "cq"], ["h"], name="cat", axis=1),
             helper.make_node("Sigmoid", ["h"], ["g"], name="sig"),
             helper.make_node("Mul", ["h", "g"], ["hg"], name="gate"),
             helper.make_node("MatMul", ["hg", "W2"], ["o"], name="mm2"),
             helper.make_node("Add", ["o", "b2"], ["act"], name="add2")]
    return _save(path, nodes, inits, t)


def test_a_gemm_of_3_minus_s_is_the_linear_vehicle(tmp_path):
    P = bv.load_connection(_linear_onnx(tmp_path / "lin.onnx"))
    assert isinstance(P, NetworkPolicy)
    F = bv.linear(s0=3.0)
    a, b = bv.Vehicle(S, F), bv.Vehicle(S, P)
    poses = np.random.default_rng(0).uniform(-4, 4, (8, 3))
    np.testing.assert_allclose(bv.simulate(b, poses, 20.0).poses, bv.simulate(a, poses, 20.0).poses, atol=1e-10)
    att_a, att_b = bv.attractor(a), bv.attractor(b)
    assert att_b.kind == "curve" and att_b.radius == pytest.approx(att_a.radius, rel=1e-10)
    ba, bb = bv.basins(a, n=80, seed=2), bv.basins(b, n=80, seed=2)
    assert ba.labels.tolist() == bb.labels.tolist()


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_onnx_evaluation_equals_onnxruntime(tmp_path, dtype):
    ort = pytest.importorskip("onnxruntime")
    path = _random_onnx(tmp_path / "r.onnx", np.random.default_rng(1), dtype=dtype)
    P = read_onnx(path)
    r = np.random.default_rng(2).uniform(0, 4, (500, 2))
    sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    ref = sess.run(None, {"obs": r.astype(dtype)})[0]
    tol = 1e-5 if dtype == np.float32 else 1e-12     # onnxruntime computes in the file's precision
    np.testing.assert_allclose(P(r), ref, rtol=tol, atol=tol)
    # and its enclosures contain it over boxes
    lo = r[:50]
    e = P.enclose(np.stack([lo, lo + 0.1], axis=-1))
    inside = lo + 0.1 * np.random.default_rng(3).uniform(0, 1, lo.shape)
    v = P(inside)
    assert np.all(e.lo <= v) and np.all(v <= e.hi)


def test_unsupported_operators_are_refused_with_their_name_and_node(tmp_path):
    inits = [numpy_helper.from_array(np.eye(2, dtype=np.float32), "W")]
    nodes = [helper.make_node("MatMul", ["obs", "W"], ["z"], name="mm"),
             helper.make_node("LeakyRelu", ["z"], ["act"], name="leaky", alpha=0.1)]
    path = _save(tmp_path / "bad.onnx", nodes, inits)
    with pytest.raises(ValueError, match=r"operator LeakyRelu \(node 'leaky'\) is not supported"):
        bv.load_connection(path)
    nodes = [helper.make_node("Sin", ["obs"], ["act"], name="wave")]
    with pytest.raises(ValueError, match=r"operator Sin \(node 'wave'\) is not supported"):
        bv.load_connection(_save(tmp_path / "sin.onnx", nodes, []))
    # an unsupported operator off the path of the chosen output is never read
    nodes = [helper.make_node("MatMul", ["obs", "W"], ["act"], name="mm"),
             helper.make_node("Sin", ["obs"], ["other"], name="wave")]
    outs = [helper.make_tensor_value_info("act", TensorProto.FLOAT, [None, 2]),
            helper.make_tensor_value_info("other", TensorProto.FLOAT, [None, 2])]
    P = bv.load_connection(_save(tmp_path / "two.onnx", nodes, inits, outputs=outs))
    assert P([1.0, 2.0]).tolist() == [1.0, 2.0]
    X3 = helper.make_tensor_value_info("obs", TensorProto.FLOAT, [None, 3])
    Y = helper.make_tensor_value_info("act", TensorProto.FLOAT, [None, 3])
    g3 = helper.make_graph([helper.make_node("Relu", ["obs"], ["act"], name="r")], "g", [X3], [Y])
    onnx.save(helper.make_model(g3), str(tmp_path / "three.onnx"))
    with pytest.raises(ValueError, match=r"has shape \[0, 3\]; a policy reads \(batch, 2\)|has shape \['\?', 3\]"):
        bv.load_connection(tmp_path / "three.onnx")
    (tmp_path / "junk.onnx").write_bytes(b"\x08\x07garbage")
    with pytest.raises(ValueError, match="not an ONNX model"):
        bv.load_connection(tmp_path / "junk.onnx")


def _cli(*args, cwd):
    code = "import sys; from bvtheory.cli import main; sys.exit(main())"
    return subprocess.run([sys.executable, "-c", code, *args], cwd=cwd, capture_output=True, text=True, timeout=600)


def test_cli_reads_onnx_and_proves_a_policy(tmp_path):
    _linear_onnx(tmp_path / "policy.onnx")
    out = _cli("simulate", "--connection", "policy.onnx", "--no-plot", "--t-final", "5", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    out = _cli("attractor", "--connection", "policy.onnx", cwd=tmp_path)
    assert out.returncode == 0 and "rest pose: r = 1.15036226" in out.stdout, out.stderr
    out = _cli("prove-basin", "--connection", "policy.onnx", "--json", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert abs(json.loads(out.stdout)["fractions"]["reach"] - 0.9962205309970474) < 1e-12   # as bv.linear(s0=3.0)


@pytest.mark.slow
def test_the_sb3_users_path(tmp_path):
    """Train PPO's default MlpPolicy on bvtheory/Vehicle3a-v0 (a small budget), export the
    deterministic policy by SB3's documented recipe, load it: equal to onnxruntime and to the
    PyTorch policy to float32 round-off; the saved model file loads to the same network;
    simulate, attractor and check run on it."""
    th = pytest.importorskip("torch")
    sb3 = pytest.importorskip("stable_baselines3")
    ort = pytest.importorskip("onnxruntime")
    import gymnasium

    import learn.gym_env  # noqa: F401  (registers the environment)

    env = gymnasium.make("bvtheory/Vehicle3a-v0")
    model = sb3.PPO("MlpPolicy", env, seed=0, n_steps=512, batch_size=64, device="cpu")
    model.learn(total_timesteps=1024)

    class OnnxableSB3Policy(th.nn.Module):      # SB3's documented export (docs: "Exporting models")
        def __init__(self, policy):
            super().__init__()
            self.policy = policy

        def forward(self, observation):
            return self.policy(observation, deterministic=True)

    path = tmp_path / "policy.onnx"
    dummy = th.randn(1, *model.observation_space.shape)
    th.onnx.export(OnnxableSB3Policy(model.policy), dummy, str(path), opset_version=17, input_names=["input"],
                   dynamo=False)
    P = bv.load_connection(path)
    assert isinstance(P, NetworkPolicy)
    r = np.random.default_rng(0).uniform(0, 4, (200, 2))
    sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    by_ort = np.concatenate([sess.run(None, {"input": r[i:i + 1].astype(np.float32)})[0] for i in range(len(r))])
    with th.no_grad():
        by_torch = model.policy(th.as_tensor(r, dtype=th.float32), deterministic=True)[0].numpy()
    np.testing.assert_allclose(P(r), by_ort, rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(P(r), by_torch, rtol=1e-5, atol=1e-5)
    # the model file itself (model.save's .zip) goes through the same export: the same network
    model.save(tmp_path / "ppo.zip")
    Q = bv.load_connection(tmp_path / "ppo.zip")
    np.testing.assert_array_equal(Q(r), P(r))
    from bvtheory.network import from_sb3

    np.testing.assert_array_equal(from_sb3(model)(r), P(r))        # and the model in memory
    veh = bv.Vehicle(S, P)
    bv.simulate(veh, [[3.0, 0.0, 3.0]], 5.0)
    att = bv.attractor(veh)
    assert att.fixed_points is not None
    rep = bv.check(veh, basin_samples=20)
    assert rep.conditions["positivity"]["not_applicable"]

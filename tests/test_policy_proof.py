"""The proved basin of a policy (S_L, S_R) -> (v_L, v_R): known answers, soundness against
independent simulation, tiny boxes, certificates."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from helpers import orbit_misses, tanh_policy

import bvtheory as bv
from bvtheory.model import model_of
from bvtheory.network import NetworkPolicy
from bvtheory.proofs._interval_map import interval_map
from bvtheory.proofs._lohner import Disc, NumpyEngine, PushSettings
from bvtheory.proofs._reduced_map import map_params, reduced_map

S = bv.inverse_square()
#: Allowance of the float orbit's own rounding against an enclosure (as tests/test_proof_engine.py).


def _gemm_onnx(path):
    """v_L = 3 - S_L, v_R = 3 - S_R as one ONNX Gemm, built with onnx.helper."""
    onnx = pytest.importorskip("onnx")
    from onnx import TensorProto, helper, numpy_helper

    X = helper.make_tensor_value_info("obs", TensorProto.FLOAT, [None, 2])
    Y = helper.make_tensor_value_info("act", TensorProto.FLOAT, [None, 2])
    inits = [numpy_helper.from_array(np.array([[-1, 0], [0, -1]], np.float32), "W"),
             numpy_helper.from_array(np.array([3, 3], np.float32), "b")]
    graph = helper.make_graph([helper.make_node("Gemm", ["obs", "W", "b"], ["act"], name="gemm", transB=1)],
                              "policy", [X], [Y], inits)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    onnx.checker.check_model(model)
    onnx.save(model, str(path))
    return path


_tanh_policy = tanh_policy


@pytest.fixture(scope="module")
def linear_proof():
    return bv.prove_basin(bv.Vehicle(S, bv.linear(s0=3.0)))


@pytest.fixture(scope="module")
def tanh_proof():
    return bv.prove_basin(bv.Vehicle(S, _tanh_policy()), resolution=16, max_depth=3)


# ------------------------------------------------------------------ known answers


def test_an_onnx_gemm_of_3_minus_s_proves_what_linear_proves(tmp_path, linear_proof):
    P = bv.load_connection(_gemm_onnx(tmp_path / "gemm.onnx"))
    assert isinstance(P, NetworkPolicy)
    pr = bv.prove_basin(bv.Vehicle(S, P))
    assert pr.stats["pushed"] == linear_proof.stats["pushed"]
    assert (pr.reach, pr.leave, pr.unresolved) == (linear_proof.reach, linear_proof.leave, linear_proof.unresolved)
    assert pr.target is not None and abs(pr.target.rho - linear_proof.target.rho) <= 1e-9 * linear_proof.target.rho


def test_the_wiring_3a_proves_what_vehicle_3a_proves(linear_proof):
    pr = bv.prove_basin(bv.Vehicle(S, bv.wiring("3a", k=1.0, c=3.0)))
    assert (pr.reach, pr.leave, pr.unresolved) == (linear_proof.reach, linear_proof.leave, linear_proof.unresolved)


def test_an_expression_policy_is_proved_through_the_interval_backend():
    P = bv.ExprPolicy("3 - s_l + 0.05*(s_r - s_l)", "3 - s_r")
    pr = bv.prove_basin(bv.Vehicle(S, P), resolution=16, max_depth=2)
    assert pr.target is not None and pr.reach > 0.5
    assert abs(pr.reach + pr.leave + pr.unresolved - 1.0) < 1e-12


def test_the_pose_form_and_a_crossed_wiring_of_a_table_are_refused_in_one_line():
    ell = bv.Stimulus.from_expr("4/(1 + ((x/1.5)**2 + y**2)/4)")
    with pytest.raises(ValueError, match="runs on the \\(r, alpha\\) map of a radial"):
        bv.prove_basin(bv.Vehicle(ell, _tanh_policy()))
    T = bv.Tabulated(np.linspace(0, 5, 11), 3 - np.linspace(0, 5, 11), kind="linear")
    with pytest.raises(ValueError, match="crossed wiring of a Tabulated"):
        bv.prove_basin(bv.Vehicle(S, bv.Wiring(T, crossed=True)))


# ------------------------------------------------------------------ soundness


def _euler_numpy(veh, poses, steps, dt=0.05):
    """An independent plain simulation: explicit Euler on the model's right-hand side evaluated by
    NumPy (``Model.numpy_rhs``, generated from the one symbolic model; not the CasADi roll-out and
    not the prover's interval maps). Returns the distances from the source (steps + 1, m) and the
    final heading errors alpha = theta - (direction to the source) in [-pi, pi) (m,)."""
    model = model_of(veh, "two-sensor")
    p = np.asarray(poses, float).copy()
    xs, ys = veh.stimulus.source
    out = [np.hypot(p[:, 0] - xs, p[:, 1] - ys)]
    with np.errstate(all="ignore"):
        for _ in range(steps):
            p = p + dt * model.numpy_rhs(p, veh.params)
            out.append(np.hypot(p[:, 0] - xs, p[:, 1] - ys))
        alpha = np.mod(p[:, 2] - np.arctan2(ys - p[:, 1], xs - p[:, 0]) + math.pi, 2 * math.pi) - math.pi
    return np.array(out), alpha


def _held_out(proof, n, seed):
    """Poses drawn uniformly in proved cells' (r, alpha) boxes, turned about the source by a random
    angle (points the proof never evaluated): (poses, labels)."""
    rng = np.random.default_rng(seed)
    lab = proof.label
    cells = np.flatnonzero(lab != 0)
    if not cells.size:
        return np.empty((0, 3)), np.empty(0, lab.dtype)
    pick = rng.choice(cells, n)
    z = proof.lo[pick] + (proof.hi[pick] - proof.lo[pick]) * rng.uniform(size=(n, 2))
    phi = rng.uniform(-math.pi, math.pi, n)
    xs, ys = proof.vehicle.stimulus.source
    theta = phi + math.pi + z[:, 1]
    poses = np.column_stack([xs + z[:, 0] * np.cos(phi), ys + z[:, 0] * np.sin(phi), theta])
    return poses, lab[pick]


def _check_against_simulation(proof, n, seed, steps=4000, poses=None):
    """Held-out poses of proved cells (or ``poses``, labelled by ``proof.classify``) simulated
    independently: every reach pose stays within r_max and ends at the target's fixed point (its
    radius and, modulo 2 pi, its heading error), every leave pose goes beyond r_max."""
    if poses is None:
        poses, lab = _held_out(proof, n, seed)
        assert (proof.classify(poses)[lab == 1] == "reach").all() and (proof.classify(poses)[lab == 2] == "leave").all()
    else:
        lab = np.select([proof.classify(poses) == "reach", proof.classify(poses) == "leave"], [1, 2], 0)
    r, alpha = _euler_numpy(proof.vehicle, poses, steps)
    reach, leave = lab == 1, lab == 2
    if reach.any():
        tz = proof.target.z_star
        # every reach pose stays within r_max and ends at the target's radius (rest or circle)
        assert np.all(np.nanmax(r[:, reach], axis=0) <= proof.r_max)
        assert np.all(np.abs(r[-1, reach] - tz[0]) < 1e-3), np.max(np.abs(r[-1, reach] - tz[0]))
        turn = np.abs(np.remainder(alpha[reach] - tz[1] + math.pi, 2 * math.pi) - math.pi)
        assert np.all(turn < 1e-3), np.max(turn)
    if leave.any():   # every leave pose goes beyond r_max
        assert np.all(np.nanmax(np.where(np.isfinite(r[:, leave]), r[:, leave], np.inf), axis=0) > proof.r_max)
    return int(reach.sum()), int(leave.sum())


def test_a_random_tanh_policy_s_labels_agree_with_independent_simulation(tanh_proof):
    from bvtheory import compiled

    assert tanh_proof.stats["engine"] == ("c" if compiled.find_compiler() and compiled.jit_enabled() else "numpy")
    assert tanh_proof.target is not None and tanh_proof.reach > 0.9
    n_reach, _ = _check_against_simulation(tanh_proof, 3000, seed=1)
    assert n_reach > 1000


@pytest.mark.parametrize("name", ["2a", "2b", "3a", "3b"])
def test_the_linear_wirings_proved_basins_against_long_simulations(name):
    veh = bv.Vehicle(S, bv.wiring(name, k=1.0, c=3.0))
    pr = bv.prove_basin(veh, resolution=16, max_depth=3)
    if name == "3a":
        assert pr.target is not None and pr.reach > 0.95
    elif name == "2a":   # rests facing away: its target straddles alpha = +-pi (test_2a_... below)
        assert pr.target is not None and pr.reach > 0.4
    else:   # 2b, 3b have no attracting fixed point; they leave backing away (2b) or driving away (3b)
        assert pr.target is None and pr.reach == 0.0 and pr.leave > 0.9
        assert pr.stats["escape"].get("centre", math.pi) == (0.0 if name == "2b" else math.pi)
    n_reach, n_leave = _check_against_simulation(pr, 1000, seed=2)
    assert (n_reach > 300) == (name in ("2a", "3a"))
    assert (n_leave > 800) == (name in ("2b", "3b"))


@pytest.fixture(scope="module")
def proof_2a():
    return bv.prove_basin(bv.Vehicle(S, bv.wiring("2a", k=1.0, c=3.0)), resolution=16, max_depth=3)


def test_2a_s_target_straddles_the_seam_at_its_rest_pose_facing_away(proof_2a):
    """Vehicle 2a's attracting rest pose faces away from the source (docs/controllers.md): its
    target N lies around alpha* = +-pi, its bounding box across the seam of [-pi, pi)."""
    t = proof_2a.target
    assert t is not None and abs(abs(t.z_star[1]) - math.pi) < 1e-12
    assert abs(t.z_star[0] - math.sqrt(4 / 3 - 0.01)) < 1e-9          # r_m = sqrt(r0^2 - delta^2/4)
    blo, bhi = t.bounding_box()
    assert blo[1] < -math.pi < bhi[1] or blo[1] < math.pi < bhi[1]
    # a leaf on either side of the seam, near the rest pose, lies in N modulo 2 pi
    r = t.z_star[0]
    both = np.array([[r - 1e-3, -math.pi], [r - 1e-3, math.pi - 1e-3]])
    assert t.contains(both, both + 1e-3).all()
    assert not t.contains(np.array([[r, -0.01]]), np.array([[r + 1e-3, 0.01]])).any()   # facing the source
    assert proof_2a.reach > 0.4 and proof_2a.leave > 0.3


def test_2a_s_proved_reach_against_long_simulations(proof_2a):
    """3000 held-out poses of proved cells and 3000 random start poses of the start square, 4000
    Euler steps (t = 200) of the independent NumPy simulation: zero exceptions."""
    n_reach, n_leave = _check_against_simulation(proof_2a, 3000, seed=3)
    assert n_reach > 1000 and n_leave > 500
    rng = np.random.default_rng(4)
    h = proof_2a.half_width
    xy = rng.uniform(-h, h, (3000, 2))
    toward = np.arctan2(-xy[:, 1], -xy[:, 0])
    spread = proof_2a.heading_spread
    poses = np.column_stack([xy, toward + rng.uniform(-spread, spread, 3000)])
    n_reach, n_leave = _check_against_simulation(proof_2a, 0, 0, poses=poses)
    assert n_reach > 1000 and n_leave > 900


def test_2a_s_c_and_numpy_engines_agree_across_the_seam():
    from bvtheory.proofs._radial import prove_radial_basin

    veh = bv.Vehicle(S, bv.wiring("2a", k=1.0, c=3.0))
    a, b = (prove_radial_basin(veh, resolution=16, max_depth=1, backend=e) for e in ("c", "numpy"))
    assert (a.stats["engine"], b.stats["engine"]) == ("c", "numpy")
    assert np.array_equal(a.lo, b.lo) and np.array_equal(a.label, b.label) and a.reach > 0


def _tiny_box_misses(veh, dt_float, n, steps=40, seed=0, backend="numpy"):
    """Tiny boxes (width 1e-7) through ``steps`` steps of the NumPy or the compiled engine (dt =
    0.05, the policy's network enclosures): how many have a float orbit (step ``dt_float``)
    outside some step's enclosure."""
    from bvtheory.proofs._cengine import make_engine

    imap = interval_map(reduced_map(veh), map_params(veh, 0.05))
    settings = PushSettings(k_max=steps, max_growth=1e12, region=Disc(1e9), target=None)
    eng = NumpyEngine(imap, settings) if backend == "numpy" else make_engine(imap, settings, "c")
    if eng.name != backend:
        pytest.skip("no C compiler")
    rng = np.random.default_rng(seed)
    lo = np.column_stack([rng.uniform(0.5, 7.0, n), rng.uniform(-math.pi, math.pi, n)])
    hi = lo + 1e-7
    out = eng.push(lo, hi, record=True)
    assert np.all(out.k == steps)
    return orbit_misses(out, veh, lo, hi, steps, dt_float)


@pytest.mark.parametrize("backend", ["numpy", "c"])
def test_tiny_boxes_through_the_policy_enclosure_contain_the_float_orbit(backend):
    assert _tiny_box_misses(bv.Vehicle(S, _tanh_policy()), 0.05, n=1000, backend=backend) == 0


@pytest.mark.parametrize("backend", ["numpy", "c"])
def test_tiny_boxes_catch_a_broken_policy_map(backend):
    assert _tiny_box_misses(bv.Vehicle(S, _tanh_policy()), 0.0499, n=200, steps=10, backend=backend) > 150


def test_the_network_s_interval_derivatives_enclose_its_forward_pass():
    rng = np.random.default_rng(5)
    prog = _tanh_policy(3).program
    c = rng.uniform(-1, 5, (3000, 2))
    w = 10 ** rng.uniform(-9, 0, (3000, 2))
    lo, hi = c - w, c + w
    vl, vh, gl, gh, hl, hh = prog.enclose_derivatives(lo, hi)
    for _ in range(4):
        x = lo + (hi - lo) * rng.uniform(size=lo.shape)
        v, g, h = prog.forward(x, 2)
        assert np.all((vl <= v) & (v <= vh)) and np.all((gl <= g) & (g <= gh)) and np.all((hl <= h) & (h <= hh))



def test_the_network_s_diagonal_enclosures_hold_its_outputs_at_equal_readings_narrower_than_the_partials():
    """u_i(s) = v_i(s, s) and its derivatives along (1, 1): the forward pass at (x, x) inside them,
    and u' narrower (in the median) than the sum of the separately enclosed partials d_l v + d_r v."""
    from bvtheory.proofs._reduced_map import reduced_map

    rng = np.random.default_rng(7)
    pol = _tanh_policy(3)
    prog = pol.program
    c = rng.uniform(-1, 5, 3000)
    w = 10 ** rng.uniform(-9, 0, 3000)
    lo, hi = c - w, c + w
    d = prog.enclose_diagonal(lo, hi)
    for _ in range(4):
        x = lo + (hi - lo) * rng.uniform(size=lo.shape)
        v, g, h = prog.forward(np.column_stack([x, x]), 2)
        for k, u in enumerate((v, g.sum(axis=-1), h.sum(axis=(-2, -1)))):
            assert np.all((d[2 * k] <= u) & (u <= d[2 * k + 1]))
            node = prog.diagonal_node(1, k)
            assert np.allclose(node._imp_(x), u[:, 1], rtol=0, atol=1e-12)
    full = prog.enclose_derivatives(np.column_stack([lo, lo]), np.column_stack([hi, hi]))
    sum_width = (full[3][..., 0] + full[3][..., 1]) - (full[2][..., 0] + full[2][..., 1])
    assert np.median((d[3] - d[2]) / sum_width) < 0.9
    # the policy's interval form holds the diagonal nodes (W(s, s) and its derivative)
    from bvtheory.proofs._interval_map import interval_map
    from bvtheory.proofs._reduced_map import map_params

    veh = bv.Vehicle(S, pol)
    imap = interval_map(reduced_map(veh), map_params(veh, 0.05))
    assert any(op[0] == "dnet" for op in imap.prog_fj.tape) or any(
        op[0] == "mv" and any(o[0] == "dnet" for o in op[1].tape) for op in imap.prog_fj.tape)



def _pair_boxes(rng: np.random.Generator, n: int = 3000) -> tuple[np.ndarray, ...]:
    """Random boxes of nearby readings (s_l, s_r), 1e-9 to 0.1 wide, and the boxes (s_l, hull(s_r,
    s_l)) that contain them, as the Jacobian program's pairs meet them: lo, hi, slo, shi and the
    half-widths w (n, 2)."""
    c = rng.uniform(-1, 5, (n, 1)) + np.column_stack([np.zeros(n), rng.uniform(-0.05, 0.05, n)])
    w = 10 ** rng.uniform(-9, -1, (n, 2))
    lo, hi = c - w, c + w
    slo, shi = lo.copy(), hi.copy()
    slo[:, 1], shi[:, 1] = np.minimum(lo[:, 0], lo[:, 1]), np.maximum(hi[:, 0], hi[:, 1])
    return lo, hi, slo, shi, w


def test_the_network_s_pair_of_enclosures_holds_its_forward_pass():
    """Program.enclose_pair: the bounds over a box and over a box that contains it, (s_l, hull(s_r,
    s_l)), from one order-2 pass over the latter and the mean-value forms about the smaller box's
    centre, hold the forward pass at random points of each; with a containing box shifted off the
    box, the smaller box's do not (the test can fail)."""
    rng = np.random.default_rng(11)
    prog = _tanh_policy(3).program
    lo, hi, slo, shi, w = _pair_boxes(rng)
    for (a, b), e in zip(((lo, hi), (slo, shi)), prog.enclose_pair(lo, hi, slo, shi)):
        for _ in range(4):
            x = a + (b - a) * rng.uniform(size=a.shape)
            for v, k in zip(prog.forward(x, 2), (0, 2, 4)):
                assert np.all((e[k] <= v) & (v <= e[k + 1]))
    shift = (0.5 * (shi - slo) + 1e-3) * [0, 1]
    bad = prog.enclose_pair(lo + shift, hi + shift, slo, shi)[0]
    v = prog.forward(hi + shift, 0)[0]
    assert np.sum((v < bad[0]) | (v > bad[1])) > 100


def test_the_network_s_pair_encloses_its_outputs_at_equal_readings_over_the_first_reading():
    """Program.enclose_pair with ``diagonal``: the pair's bounds unchanged (the same bits), and the
    diagonal's u, u', u'' over s in s_l (from the containing box's pass with the direction (1, 1)
    as one more column) hold the forward pass at (x, x), x in s_l, and are no wider than 2x
    enclose_diagonal's in the median of narrow boxes, and the bounds at the forms' centre (c, c)
    hold the forward pass there; where the containing box's second reading does not hold s_l, NaN
    (the test can fail)."""
    rng = np.random.default_rng(13)
    prog = _tanh_policy(3).program
    lo, hi, slo, shi, w = _pair_boxes(rng)
    small, sup, diag, at_c = prog.enclose_pair(lo, hi, slo, shi, diagonal=True)
    for got, ref in zip((small, sup), prog.enclose_pair(lo, hi, slo, shi)):
        for a, b in zip(got, ref):
            assert np.array_equal(a, b, equal_nan=True)
    assert np.isfinite(np.array(diag)).all()
    for x in (lo[:, 0], hi[:, 0], *(lo[:, 0] + w[:, 0] * 2 * rng.uniform(size=len(lo)) for _ in range(4))):
        v, g, h = prog.forward(np.column_stack([x, x]), 2)
        for k, u in enumerate((v, g.sum(axis=-1), h.sum(axis=(-2, -1)))):
            assert np.all((diag[2 * k] <= u) & (u <= diag[2 * k + 1]))
    mid = 0.5 * (lo[:, 0] + hi[:, 0])   # the forms' centre c: u(c), u'(c) (u'' not enclosed there)
    v, g, _ = prog.forward(np.column_stack([mid, mid]), 1)
    assert np.isfinite(np.array(at_c[:4])).all() and np.isnan(np.array(at_c[4:])).all()
    for k, u in enumerate((v, g.sum(axis=-1))):
        assert np.all((at_c[2 * k] <= u) & (u <= at_c[2 * k + 1]))
    alone = prog.enclose_diagonal(lo[:, 0], hi[:, 0])
    narrow = (w[:, 0] < 1e-4) & (w[:, 1] < 1e-4)
    assert np.median(((diag[3] - diag[2]) / (alone[3] - alone[2]))[narrow]) < 2.0
    off = slo.copy()
    off[:, 1] = lo[:, 0] + 0.5 * w[:, 0]
    assert np.isnan(prog.enclose_pair(lo, hi, off, shi, diagonal=True)[2][0]).all()


# ------------------------------------------------------------------ certificates


def _forged(tmp_path, path, edit):
    from bvtheory.certificates import _format_v2 as F

    meta = json.loads(path.read_text())
    with np.load(path.with_suffix(".npz")) as z:
        arrays = {k: z[k].copy() for k in z.files}
    edit(meta["vehicle"]["connection"])
    body = {k: v for k, v in meta.items() if k not in ("format", "version", "hypotheses", "arrays", "sha256")}
    return F.write_certificate(tmp_path / "forged.json", body, arrays)   # digests recomputed: a forger


def test_a_network_policy_s_certificate_is_valid_and_a_forged_weight_invalid(tmp_path):
    pr = bv.prove_basin(bv.Vehicle(S, _tanh_policy()), resolution=16, max_depth=1)
    assert pr.target is not None
    path = pr.save(tmp_path / "c.json")
    res = bv.verify_certificate(path)
    assert res.verdict == "valid", res.failures

    def weight(c):
        c["program"][3][3] = [2.95, 3.0]     # v_L = 2.95 - S_L + ...: the rest pose moves

    res = bv.verify_certificate(_forged(tmp_path, path, weight))
    assert res.verdict == "invalid" and {f["check"] for f in res.failures} - {"digests"}


def test_an_expression_policy_s_certificate_is_valid(tmp_path):
    P = bv.wiring("3a", k=1.0, c=3.0)
    pr = bv.prove_basin(bv.Vehicle(S, P), resolution=16, max_depth=1)
    res = bv.verify_certificate(pr.save(tmp_path / "c.json"))
    assert res.verdict == "valid", res.failures


def _edited(tmp_path, path, edit, name):
    """The certificate at ``path`` with its JSON edited by ``edit`` and its digests recomputed."""
    from bvtheory.certificates import _format_v2 as F

    meta = json.loads(path.read_text())
    with np.load(path.with_suffix(".npz")) as z:
        arrays = {k: z[k].copy() for k in z.files}
    edit(meta, arrays)
    body = {k: v for k, v in meta.items() if k not in ("format", "version", "hypotheses", "arrays", "sha256")}
    return F.write_certificate(tmp_path / name, body, arrays)


def test_2a_s_certificate_across_the_seam_is_valid_and_forgeries_invalid(tmp_path):
    """The checker reads a target across alpha = +-pi modulo 2 pi: the genuine certificate and the
    same target stated a turn further (z* + 2 pi) are VALID; the target moved to the rest pose
    facing the source (repelling), a reach cell's rank lowered to 0 (its image claimed in N), and a target whose box
    spans a whole turn are INVALID."""
    pr = bv.prove_basin(bv.Vehicle(S, bv.wiring("2a", k=1.0, c=3.0)), resolution=16, max_depth=2)
    assert pr.target is not None and pr.reach > 0.2
    path = pr.save(tmp_path / "c.json")
    res = bv.verify_certificate(path)
    assert res.verdict == "valid", res.failures

    def turn(meta, arrays):
        t = meta["target"]
        t["z_star"][1] += 2 * math.pi
        e = [v + 2 * math.pi for v in t["cover"]["edges"][1]]
        t["cover"]["edges"][1] = [e[0] - 1e-12, *e[1:-1], e[-1] + 1e-12]   # the shift's rounding

    # the target is checked whole whatever the sample; 20 random cells keep the test fast
    res = bv.verify_certificate(_edited(tmp_path, path, turn, "turn.json"), sample=20, seed=1)
    assert res.verdict == "sampled" and not res.failures, res.failures

    def facing(meta, arrays):
        meta["target"]["z_star"][1] = 0.0

    def rank_zero(meta, arrays):
        c = int(np.flatnonzero((arrays["label"] == 1) & (arrays["rank"] >= 1))[0])
        arrays["rank"][c] = 0

    def whole_turn(meta, arrays):
        meta["target"]["T_inv"] = [[row[0], row[1] * 1e-3] for row in meta["target"]["T_inv"]]

    for edit, checks, sample in ((facing, {"target"}, 20), (rank_zero, {"reach"}, None), (whole_turn, {"target"}, 20)):
        res = bv.verify_certificate(_edited(tmp_path, path, edit, f"{edit.__name__}.json"), sample=sample, seed=1)
        assert res.verdict == "invalid" and {f["check"] for f in res.failures} & checks, (edit.__name__, res.failures)


def test_step_claims_whose_radius_touches_zero_are_confirmed(tmp_path):
    """Cells of 2a's default proof whose step passes over the source claim r' in [0, u]: the
    checker's ball of that range reaches about u 2^-30 below 0 (arb rounds its radius up), and
    r' = hypot >= 0 confirms the claim's lower end; the same claim with its upper end lowered to
    u / 2 fails."""
    from bvtheory.certificates import _balls as B
    from bvtheory.certificates._ball_map import BallMap
    from bvtheory.certificates._step_claims import OK, StepChecker

    pr = bv.prove_basin(bv.Vehicle(S, bv.wiring("2a", k=1.0, c=3.0)))
    path = pr.save(tmp_path / "c.json")
    with np.load(path.with_suffix(".npz")) as z:
        a = {k: z[k].copy() for k in z.files}
    ptr = a["step_ptr"]
    row = np.flatnonzero((a["E_lo"][:, 0] == 0.0) & (a["E_hi"][:, 0] > 0.0))
    cells = np.unique(np.searchsorted(ptr, row, side="right") - 1)
    assert cells.size >= 2
    sc = StepChecker(BallMap(pr.vehicle, pr.dt, "r-alpha"))
    names = ("E_lo", "E_hi", "c", "A", "R_lo", "R_hi", "mv")
    with B.flint().ctx.workprec(B.PRECISION):
        for c in cells:
            st = {k: a[k][ptr[c]:ptr[c + 1]].copy() for k in names}
            assert sc.check_cell(pr.lo[c], pr.hi[c], st)[0] == OK, c
        c = cells[0]
        st = {k: a[k][ptr[c]:ptr[c + 1]].copy() for k in names}
        j = int(np.flatnonzero(st["E_lo"][:, 0] == 0.0)[0])
        st["E_hi"][j, 0] *= 0.5
        st["mv"][j] = False
        assert sc.check_cell(pr.lo[c], pr.hi[c], st)[0] != OK


# ------------------------------------------------------------------ end to end


@pytest.mark.slow
def test_an_sb3_ppo_policy_end_to_end(tmp_path):
    """PPO("MlpPolicy") for a small budget on bvtheory/Vehicle3a-v0, exported to ONNX by SB3's
    documented recipe (a module returning the deterministic action), proved by `bvtheory
    prove-basin --connection policy.onnx --certificate cert.json`, and the certificate VALID in
    `bvtheory verify-certificate`."""
    import subprocess
    import sys

    th = pytest.importorskip("torch")
    sb3 = pytest.importorskip("stable_baselines3")
    pytest.importorskip("onnx")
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

    th.onnx.export(OnnxableSB3Policy(model.policy), th.randn(1, *model.observation_space.shape),
                   str(tmp_path / "policy.onnx"), opset_version=17, input_names=["input"], dynamo=False)

    def cli(*argv):
        code = "import sys; from bvtheory.cli import main; sys.exit(main())"
        return subprocess.run([sys.executable, "-c", code, *argv], cwd=tmp_path, capture_output=True, text=True,
                              timeout=3600)

    out = cli("prove-basin", "--connection", "policy.onnx", "--resolution", "8", "--decide", "0.9",
              "--certificate", "cert.json", "--json")
    assert out.returncode == 0, out.stderr
    fr = json.loads(out.stdout)["fractions"]
    assert abs(fr["reach"] + fr["leave"] + fr["unresolved"] - 1.0) < 1e-12
    out = cli("verify-certificate", "cert.json")
    assert out.returncode == 0 and "VALID" in out.stdout, out.stdout + out.stderr


@pytest.mark.slow
def test_the_default_certificate_of_a_tanh_policy_holds_on_a_sample_of_its_cells(tmp_path):
    """The default certificate (up to seven refinement levels; the fast test above re-checks every
    cell of a one-level certificate): 300 of its cells, drawn at random, re-checked by the
    checker's own arb replay of the network, every claim confirmed. (All of its 3760 cells verify
    VALID too, in about 650 s of the Python checker.)"""
    pr = bv.prove_basin(bv.Vehicle(S, _tanh_policy()))
    res = bv.verify_certificate(pr.save(tmp_path / "c.json"), sample=300, seed=5)
    assert res.verdict == "sampled" and not res.failures, res.failures[:3]


@pytest.mark.slow
def test_2a_s_default_certificate_holds_on_a_sample_of_its_cells(tmp_path):
    """Vehicle 2a's default proof (about 14,000 cells, its target across alpha = +-pi): its target
    and 2000 random cells confirmed by the Python checker (every cell takes about 70 s; the cells
    that pass over the source are re-checked one by one in the fast set)."""
    pr = bv.prove_basin(bv.Vehicle(S, bv.wiring("2a", k=1.0, c=3.0)))
    assert pr.reach > 0.45 and pr.leave > 0.45
    res = bv.verify_certificate(pr.save(tmp_path / "c.json"), sample=2000, seed=7)
    assert res.verdict == "sampled" and not res.failures, res.failures[:3]

"""bv.check: the paper's conditions on F, proved or refuted, on vehicles whose verdict is known."""

import json

import numpy as np
import pytest

import bvtheory as bv
from bvtheory.checks import BASIN_THRESHOLD, S0_FRACTION, check, weakest_reading

#: d = delta / 10: a vehicle that turns fast enough for every start pose of the paper's square
#: to come back (with the default delta = d about 29% leave, see tests/test_basins.py).
FAST_TURNING = {"delta": 0.2, "d": 0.02}
#: The weakest reading in the square |x|, |y| <= 5: the corner, S = 4 / (1 + 0.25 * 50).
S_LO = 4 / 13.5
#: The staircase RBF of tests/test_intervals.py: F' > 0 only on (0.33855, 0.33883).
STAIRCASE_WIDTH = 0.21397458117368612
SLIVER = (0.33855, 0.33883)


def vehicle(F, **geometry):
    return bv.Vehicle(bv.inverse_square(), F, **(geometry or FAST_TURNING))


def assert_json_safe(rep):
    text = json.dumps(rep.to_dict(), allow_nan=False)
    assert json.loads(text)["passed"] == rep.passed


def test_weakest_reading_is_the_corner():
    assert weakest_reading(bv.inverse_square(), 5.0) == pytest.approx(S_LO, rel=1e-12)
    # an off-centre source: the square moves with it
    assert weakest_reading(bv.inverse_square(centre=(2.0, -1.0)), 5.0) == pytest.approx(S_LO, rel=1e-12)


@pytest.mark.slow
def test_linear_3_5_passes_with_basin():
    rep = check(vehicle(bv.linear(s0=3.5)), basin_samples=100)
    assert rep.passed, rep.reasons
    assert rep.s0 == 3.5 and rep.distance_to_peak == 0.5 and rep.s_lo == pytest.approx(S_LO)
    c = rep.conditions
    assert c["monotonicity"]["margin"] == -1.0  # F' = -1 exactly
    assert c["zero_crossing"]["margin"] == pytest.approx(3.5 - S0_FRACTION * 4)
    assert "certificate" in c["positivity"] and "certificate" in c["monotonicity"]
    assert rep.basin_fraction == 1.0 >= BASIN_THRESHOLD
    assert rep.reasons == [r for r in rep.reasons if r.startswith("all conditions hold")]
    assert rep.attractor["kind"] == "curve"
    assert_json_safe(rep)


@pytest.mark.slow
def test_linear_3_5_default_geometry_fails_only_the_basin():
    # about a third of the start set leaves: the proof settles the fail
    rep = check(vehicle(bv.linear(s0=3.5), delta=0.2, d=0.2), basin_samples=100)
    assert not rep.passed and rep.conditions["basin"]["decided_by"] == "proof"
    assert [k for k, c in rep.conditions.items() if not c["passed"]] == ["basin"]
    assert 0.6 < rep.basin_fraction < 0.85 and "left" in rep.reasons[0]


@pytest.mark.slow
def test_linear_4_passes_conditions_and_continuous_basin():
    F = bv.linear(s0=4.0)
    rep = check(vehicle(F), basin_samples=0)
    assert rep.passed and rep.s0 == 4.0 and rep.distance_to_peak == 0.0
    assert "basin not sampled" in rep.reasons[0]
    assert check(vehicle(F), basin_samples=50, model="continuous").passed
    # the two-sensor vehicle cannot rest at the source (its sensors never both read 4)
    two = check(vehicle(F), basin_samples=50)
    assert not two.passed and two.conditions["basin"]["passed"] is False
    assert "no rest set" in two.conditions["basin"]["reason"]


def test_never_zero_fails_ii_with_reason():
    rep = check(vehicle(bv.linear(s0=5.0)), basin_samples=0)
    assert not rep.passed and rep.s0 is None
    assert rep.conditions["positivity"]["passed"] and rep.conditions["monotonicity"]["passed"]
    assert not rep.conditions["zero_crossing"]["passed"]
    assert len(rep.reasons) == 1 and "never reaches zero" in rep.reasons[0]
    assert_json_safe(rep)


def test_vehicle_3b_fails_iii_with_counterexample():
    F = bv.linear(s0=3.0, k=-1.0)  # F = s - 3, increasing
    rep = check(vehicle(F), basin_samples=0)
    mono = rep.conditions["monotonicity"]
    assert not rep.passed and not mono["passed"]
    s = mono["counterexample"]
    assert S_LO <= s <= 4.0 and F.derivative(s) > 0 and mono["counterexample_value"][0] > 0
    assert any("F' < 0 fails" in r for r in rep.reasons)


def test_sliver_rbf_fails_iii_in_the_sliver():
    F = bv.RBF(3.5 - np.linspace(0, 4, 10), s_max=4.0, width=STAIRCASE_WIDTH)
    rep = check(vehicle(F), basin_samples=0)
    mono = rep.conditions["monotonicity"]
    assert not rep.passed and not mono["passed"]
    assert SLIVER[0] < mono["counterexample"] < SLIVER[1]
    assert rep.conditions["positivity"]["passed"] and rep.conditions["zero_crossing"]["passed"]
    assert len(rep.reasons) == 1 and "0.338" in rep.reasons[0]


def test_default_width_rbf_rises_at_the_low_edge():
    # weights 3.5 - c_i with the default width (the centre spacing): the kernel sum is smaller
    # near s = 0 (no kernels to the left), so F rises up to s ~ 0.4, past s_lo = 0.296
    F = bv.RBF(3.5 - np.linspace(0, 4, 10), s_max=4.0)
    rep = check(vehicle(F), basin_samples=0)
    cex = rep.conditions["monotonicity"]["counterexample"]
    assert not rep.passed and S_LO <= cex < 0.45 and F.derivative(cex) > 0


def test_s0_2_fails_ii():
    rep = check(vehicle(bv.linear(s0=2.0)), basin_samples=0)
    assert not rep.passed and rep.s0 == 2.0
    assert [k for k, c in rep.conditions.items() if c["passed"] is False] == ["zero_crossing"]
    assert rep.conditions["zero_crossing"]["margin"] == pytest.approx(2.0 - 3.0)
    assert "50% of its peak" in rep.reasons[0]


def test_negative_sliver_below_s0_fails_i():
    # (4 (s - 1.7)^2 - 1e-9)(3.5 - s) is negative on 1.7004 +- 1.6e-5 only: the vehicle would stop
    # there. The zero-crossing scan (a grid, spacing 9e-4) misses the dip and reports s0 = 3.5,
    # but the positivity proof on [s_lo, s0) finds it
    F = bv.Connection.from_expr("(4*(s - 1.7004)**2 - 1e-9)*(3.5 - s)")
    rep = check(vehicle(F), basin_samples=0)
    assert rep.s0 == pytest.approx(3.5)
    pos = rep.conditions["positivity"]
    assert not rep.passed and not pos["passed"]
    assert abs(pos["counterexample"] - 1.7004) < 1.6e-5 and F(pos["counterexample"]) < 0
    assert any("F > 0 fails" in r for r in rep.reasons)


def test_str_is_readable():
    text = str(check(vehicle(bv.linear(s0=3.0, k=-1.0)), basin_samples=0))
    lines = text.splitlines()
    assert lines[0].startswith("bv.check: FAILED")
    assert any(line.strip().startswith("(iii) monotonicity") and "FAIL" in line for line in lines)
    assert "reasons:" in lines


def test_analysis_failure_becomes_a_failed_condition():
    # atan2 cannot be bounded by the interval prover: check answers, with the reason
    F = bv.Connection.from_expr("atan2(1, s) - 0.5")
    rep = check(vehicle(F), basin_samples=0)
    assert not rep.passed
    assert any("could not be analysed" in c["reason"] for c in rep.conditions.values())
    assert_json_safe(rep)


@pytest.mark.parametrize("kwargs, exc, match", [
    ({"basin_samples": -1}, ValueError, "`basin_samples`"),
    ({"basin_samples": 1.5}, TypeError, "`basin_samples`"),
    ({"region_half_width": 0.0}, ValueError, "`region_half_width`"),
    ({"region_half_width": float("inf")}, ValueError, "`region_half_width`"),
    ({"model": "three-sensor"}, ValueError, "`model`"),
    ({"t_final": -1.0}, ValueError, "`t_final`"),
])
def test_rejects_nonsense(kwargs, exc, match):
    with pytest.raises(exc, match=match):
        check(vehicle(bv.linear(s0=3.5)), **kwargs)


def test_rejects_non_vehicle():
    with pytest.raises(TypeError, match="`vehicle`"):
        check(bv.linear(s0=3.5))


def test_stability_is_reported_on_demand():
    rep = check(vehicle(bv.linear(s0=3.5)), basin_samples=0)
    stab = rep.stability
    assert isinstance(stab, dict) and ("verdict" in stab or "error" in stab)
    assert rep.stability is stab  # computed once
    assert rep.to_dict()["stability"] == json.loads(json.dumps(stab, allow_nan=False))
    assert "local stability" in str(rep)


# ---------------------------------------------------------------- basin="auto" | "proof" | "sample"


def _stub_proof(monkeypatch, reach, leave, calls=None, error=None):
    from types import SimpleNamespace

    import bvtheory.checks as checks

    def fake(vehicle, region, resolution, att=None, max_cells=None):
        if calls is not None:
            calls.append(resolution)
        if error is not None:
            raise error
        return SimpleNamespace(reach=reach, leave=leave, unresolved=1 - reach - leave, wall_time=0.01, n_cells=64,
                               dt=0.05, target=object(), reason="", stats={"stop": "cell budget spent"})

    monkeypatch.setattr(checks, "_prove", fake)


def test_auto_basin_passed_by_the_proof(monkeypatch):
    _stub_proof(monkeypatch, 0.95, 0.01)
    rep = check(vehicle(bv.linear(s0=3.5)), basin_samples=20)
    b = rep.conditions["basin"]
    assert rep.passed and b["decided_by"] == "proof" and b["passed"] is True
    assert (b["reach"], b["leave"]) == (0.95, 0.01) and b["unresolved"] == pytest.approx(0.04)
    assert b["interval"] == [0.95, 0.99] and "proved" in b["reason"] and "sampled:" in b["reason"]
    assert rep.basin_fraction == 1.0                  # the sample is reported beside the proof
    d = rep.to_dict()
    assert d["basin_decided_by"] == "proof" and d["conditions"]["basin"]["reach"] == 0.95
    assert "(proved)" in rep.reasons[0]
    assert_json_safe(rep)


def test_auto_basin_failed_by_the_proof_where_the_sample_passes(monkeypatch):
    _stub_proof(monkeypatch, 0.5, 0.2)                 # at most 80% can reach
    rep = check(vehicle(bv.linear(s0=3.5)), basin_samples=20)
    b = rep.conditions["basin"]
    assert not rep.passed and b["decided_by"] == "proof" and b["passed"] is False
    assert rep.basin_fraction == 1.0 and "at most 80.00%" in rep.reasons[0]


def test_auto_basin_straddling_proof_falls_back_to_the_sample(monkeypatch):
    _stub_proof(monkeypatch, 0.5, 0.05)                # [0.5, 0.95] straddles 0.9
    rep = check(vehicle(bv.linear(s0=3.5)), basin_samples=20)
    b = rep.conditions["basin"]
    assert rep.passed and b["decided_by"] == "sample" and b["reach"] == 0.5
    assert "straddles" in b["reason"] and "decided by sampling" in b["reason"]
    assert "sampled" in rep.reasons[0] and "straddles" in rep.reasons[0]
    assert "the prover stopped: cell budget spent" in b["reason"] and b["proof"]["stop"] == "cell budget spent"


def test_auto_basin_is_one_proof_that_asks_the_question(monkeypatch):
    """One call of the adaptive prover with decide = BASIN_THRESHOLD and the cell budget (no ladder
    of grids); the prover's stop reason and cells are reported; the budget is check's argument."""
    import bvtheory.checks as checks
    import bvtheory.proofs as proofs

    calls: list = []
    real = proofs.prove_basin

    def spy(vehicle, **kw):
        calls.append(kw)
        return real(vehicle, **kw)

    monkeypatch.setattr(proofs, "prove_basin", spy)
    monkeypatch.setattr(checks, "_PROOFS", {})
    rep = check(vehicle(bv.linear(s0=3.0), delta=0.5, d=1.0), basin_samples=20, basin_max_cells=5000)
    b = rep.conditions["basin"]
    assert len(calls) == 1 and calls[0]["decide"] == BASIN_THRESHOLD and calls[0]["max_cells"] == 5000
    assert calls[0]["resolution"] == checks.PROOF_RESOLUTION
    assert b["proof"]["max_cells"] == 5000 and b["proof"]["stop"].startswith("settled")
    assert b["proof"]["cells"] > 0 and b["proof"]["rest_circle"] is True
    with pytest.raises(TypeError, match="basin_max_cells"):
        check(vehicle(bv.linear(s0=3.5)), basin_max_cells=64.0)
    with pytest.raises(ValueError, match="basin_max_cells"):
        check(vehicle(bv.linear(s0=3.5)), basin_max_cells=100)   # below the 16 x 16 base grid


@pytest.mark.slow
@pytest.mark.parametrize("delta, d, passes", [(0.2, 0.05, True), (0.5, 1.0, False)])
def test_known_basins_are_decided_by_the_proof_and_agree_with_long_simulation(delta, d, passes):
    """Known answers: F = 3 - s with delta 0.2, d 0.05 reaches its rest circle from about 98% of
    the start set (proved reach >= 0.9); with delta 0.5, d 1 about 40% leaves (1 - leave < 0.9).
    The proof decides both, and 2000 start poses simulated for t = 300 (independent plain float
    roll-outs) lie inside the proved [reach, 1 - leave] (within 3 binomial standard errors)."""
    import bvtheory.checks as checks

    checks._PROOFS.clear()
    veh = vehicle(bv.linear(s0=3.0), delta=delta, d=d)
    rep = check(veh, basin_samples=50)
    b = rep.conditions["basin"]
    assert b["decided_by"] == "proof" and b["passed"] is passes and rep.passed is passes
    assert b["proof"]["stop"].startswith("settled") and b["proof"]["rest_circle"]
    sim = bv.basins(veh, n=2000, t_final=300.0, seed=11)
    frac, se = sim.fractions["attractor"], 3 * (0.25 / 2000) ** 0.5
    assert b["reach"] - se <= frac <= 1 - b["leave"] + se


def test_no_rest_circle_fails_the_basin_without_a_proof(monkeypatch):
    """s0 above S(delta/2): no chord of length delta fits on the level circle, so there is no
    two-sensor rest set and nothing reaches it; the prover (which could prove only 'leave') is not
    run, and the sample, drawn beside, can only agree."""
    _stub_proof(monkeypatch, 0.0, 0.0, error=AssertionError("the proof ran without a rest circle"))
    veh = vehicle(bv.linear(s0=3.99), delta=0.5, d=0.2)     # S(delta/2) = 4/(1 + 0.25 * 0.0625) = 3.938
    rep = check(veh, basin_samples=20)
    b = rep.conditions["basin"]
    assert not rep.passed and b["passed"] is False and b["decided_by"] == "rest set"
    assert "no rest set" in b["reason"] and rep.basin_fraction == 0.0 and rep.basin_proof is None
    assert check(veh, basin_samples=20, basin="proof").conditions["basin"]["decided_by"] == "rest set"


def test_proof_mode_never_samples(monkeypatch):
    import importlib

    _stub_proof(monkeypatch, 0.5, 0.05)
    monkeypatch.setattr(importlib.import_module("bvtheory._basins"), "basins",
                        lambda *a, **k: pytest.fail("basin='proof' sampled"))
    rep = check(vehicle(bv.linear(s0=3.5)), basin_samples=20, basin="proof")
    b = rep.conditions["basin"]
    assert not rep.passed and b["passed"] is False and b["undecided"] is True and b["decided_by"] == "proof"
    assert rep.basin_fraction is None and "undecided" in rep.reasons[0] and "open" in str(rep)
    _stub_proof(monkeypatch, 0.93, 0.0)
    assert check(vehicle(bv.linear(s0=3.5)), basin_samples=20, basin="proof").passed


def test_sample_mode_never_proves(monkeypatch):
    _stub_proof(monkeypatch, 0.0, 1.0, error=AssertionError("basin='sample' ran the proof"))
    rep = check(vehicle(bv.linear(s0=3.5)), basin_samples=20, basin="sample")
    assert rep.passed and rep.conditions["basin"]["decided_by"] == "sample" and rep.basin_proof is None


def test_auto_samples_where_the_proof_does_not_apply(monkeypatch):
    calls: list = []
    _stub_proof(monkeypatch, 0.0, 1.0, calls=calls)
    rep = check(vehicle(bv.linear(s0=4.0)), basin_samples=20, model="continuous")
    assert rep.passed and rep.conditions["basin"]["decided_by"] == "sample" and not calls
    assert "two-sensor Euler map only" in rep.conditions["basin"]["reason"]
    # a stimulus the prover refuses (non-radial): sampled, with the prover's reason
    _stub_proof(monkeypatch, 0.0, 1.0, error=ValueError("non-radial stimulus"))
    rep = check(vehicle(bv.linear(s0=3.5)), basin_samples=20)
    assert rep.conditions["basin"]["decided_by"] == "sample" and "non-radial" in rep.conditions["basin"]["reason"]
    rep = check(vehicle(bv.linear(s0=3.5)), basin_samples=20, basin="proof")
    assert not rep.passed and rep.conditions["basin"]["undecided"] and "non-radial" in rep.reasons[0]


def test_basin_samples_0_skips_every_mode(monkeypatch):
    _stub_proof(monkeypatch, 0.0, 1.0, error=AssertionError("skipped basin ran the proof"))
    for mode in ("auto", "proof", "sample"):
        rep = check(vehicle(bv.linear(s0=3.5)), basin_samples=0, basin=mode)
        assert rep.passed and rep.conditions["basin"]["skipped"]


def test_rejects_unknown_basin_mode():
    with pytest.raises(ValueError, match="`basin`"):
        check(vehicle(bv.linear(s0=3.5)), basin="guess")


@pytest.mark.parametrize("expr, s0, order", [("(4 - s)**2", 4.0, 2), ("(3 - s)**3", 3.0, 3)])
def test_positivity_and_monotonicity_with_a_zero_of_higher_order(expr, s0, order):
    """F > 0 below s0 and F' < 0 below s0 by hand, F'(s0) = 0. (i) used to be "could not be
    proved"; now it is proved up to the exact zero. (iii) passes on [s_lo, s0) and says F'(s0) = 0
    (the paper's F' < 0 is what makes F strictly decreasing on the readings below s0, which holds)."""
    rep = check(vehicle(bv.Connection.from_expr(expr)), basin_samples=0)
    pos, mono = rep.conditions["positivity"], rep.conditions["monotonicity"]
    assert rep.s0 == pytest.approx(s0, abs=1e-12)
    assert pos["passed"] and pos["certificate"]["order"] == order, pos["reason"]
    assert mono["passed"] and "F'(s0) = 0" in mono["reason"] and mono["certificate"]["order"] == order - 1
    assert rep.passed
    assert_json_safe(rep)
    s = np.linspace(S_LO, s0, 4001)[:-1]
    F = bv.Connection.from_expr(expr)
    assert np.all(F(s) > 0) and np.all(F.derivative(s) < 0)


def test_touching_zero_below_s0_still_has_a_counterexample():
    """(3.5 - s)(s - 2)^2 touches 0 at s = 2 < s0 = 3.5: (i) fails, with the point."""
    rep = check(vehicle(bv.Connection.from_expr("(3.5 - s)*(s - 2)**2")), basin_samples=0)
    pos = rep.conditions["positivity"]
    assert not pos["passed"] and pos["counterexample"] == pytest.approx(2.0, abs=1e-6)


@pytest.mark.slow
def test_real_proof_decides_and_brackets_the_sample():
    # delta = d: about a third of the start set leaves; the proof fails the basin on its own, and the
    # sampled fraction lies within the proved [reach, 1 - leave]
    rep = check(vehicle(bv.linear(s0=3.5), delta=0.2, d=0.2), basin_samples=100)
    b = rep.conditions["basin"]
    assert b["decided_by"] == "proof" and b["passed"] is False
    assert b["reach"] - 0.05 <= rep.basin_fraction <= 1 - b["leave"] + 0.05   # 100 samples: +-0.05
    assert b["reach"] + b["leave"] + b["unresolved"] == pytest.approx(1.0)


@pytest.mark.parametrize("basin", ["sample", pytest.param("auto", marks=pytest.mark.slow)])
def test_check_computes_each_fact_once(monkeypatch, basin):
    """One attractor (one rest set, one s0 search) and one region check per check call,
    handed on to the basins, the stability verdict, the plot and (basin="auto") the proof."""
    import importlib

    import bvtheory.checks as checks

    monkeypatch.setattr(checks, "_PROOFS", {})   # the proof runs here, not from the cache

    calls = {"attractor": 0, "rest_set": 0, "zero_crossing": 0, "region": 0}
    att_mod = importlib.import_module("bvtheory._attractor")
    stab_mod = importlib.import_module("bvtheory.stability")
    cross_mod = importlib.import_module("bvtheory._crossings")

    def counted(name, fn):
        def wrapper(*a, **k):
            calls[name] += 1
            return fn(*a, **k)
        return wrapper

    monkeypatch.setattr(att_mod, "attractor", counted("attractor", att_mod.attractor))
    rest = counted("rest_set", att_mod.rest_set)
    monkeypatch.setattr(att_mod, "rest_set", rest)
    monkeypatch.setattr(stab_mod, "rest_set", rest)
    zc = counted("zero_crossing", cross_mod.zero_crossing)
    for mod in (att_mod, stab_mod, cross_mod):
        monkeypatch.setattr(mod, "zero_crossing", zc)
    monkeypatch.setattr(bv.Stimulus, "_check_region", counted("region", bv.Stimulus._check_region))
    rep = check(vehicle(bv.linear(s0=3.5)), basin_samples=20, basin=basin, basin_resolution=8)
    assert rep.passed and rep.stability["verdict"] == "converges"
    assert (rep.basin_proof is not None) == (basin == "auto")
    json.dumps(rep.to_dict(), allow_nan=False)
    # the proof checks its own, larger domain once more: the disc r <= r_max = 2h, not the square
    assert calls == {"attractor": 1, "rest_set": 1, "zero_crossing": 1, "region": 1 + (basin == "auto")}, calls
    assert rep.s0 == rep.rest_set.s0 == rep.attractor["s0"]


def test_one_s0_interval_a_zero_below_the_square_fails():
    """s0 is searched on [0, S(source)] only (the rest set's): F = (s - 0.05)(s - 0.08)(3.5 - s)
    first crosses + to - at 0.05, below the square's weakest reading, so the rest set lies outside
    the square's readings: (ii) fails, and (i) and (iii) are judged on all of [s_lo, S(source)]
    (F < 0 above 3.5, F' > 0 near s_lo), although F crosses again at 3.5 inside it."""
    F = bv.Connection.from_expr("(s - 0.05)*(s - 0.08)*(3.5 - s)")
    rep = check(vehicle(F), basin_samples=0)
    assert rep.s0 == pytest.approx(0.05, abs=1e-12) and rep.s0 == rep.attractor["s0"]
    assert rep.s_lo > 0.05 and not rep.passed
    for name in ("positivity", "zero_crossing", "monotonicity"):
        assert not rep.conditions[name]["passed"], name
    assert rep.conditions["positivity"]["counterexample"] > 3.5
    assert_json_safe(rep)

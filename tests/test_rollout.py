"""bvtheory.rollout: the roll-out layer's contract, on toy steps with closed-form answers and on
both backends.

Known answers: the step x' = x * p[0] + u (p[0] = 1/2, exact in binary) gives x_k = x0 / 2^k
without inputs, and with unit inputs x_k = x0 / 2^k + 2 (1 - 1/2^k) -- exact in floating point
for the small k used, so both backends must give these numbers bit for bit.
"""

import casadi as ca
import numpy as np
import pytest
from helpers import env

from bvtheory import _cache, compiled, rollout, simd
from bvtheory.steps import Step

BACKENDS = ["", "0"]                  # the default policy (SIMD where available) and BVTHEORY_SIMD=0


def _halving(tag, with_input=False):
    x, p = ca.SX.sym("x", 2), ca.SX.sym("p", 1)
    if with_input:
        u = ca.SX.sym("u", 2)
        return Step(ca.Function(f"halve_u_{tag}", [x, p, u], [x * p[0] + u]), ("toy", "halve-u", tag))
    return Step(ca.Function(f"halve_{tag}", [x, p], [x * p[0]]), ("toy", "halve", tag))


X0 = np.array([[1.0, -3.0], [8.0, 0.5], [2.0, 2.0], [4.0, -1.0], [6.0, 7.0]])   # 5 states: padded blocks


@pytest.mark.parametrize("switch", BACKENDS)
def test_trajectories_and_final_states_known_answer(switch):
    with env(BVTHEORY_SIMD=switch):
        st = _halving("a")
        tr = rollout.trajectories(st, X0, [0.5], 6)
        fin = rollout.final_states(st, X0, [0.5], 6)
    want = X0[:, None, :] / 2.0 ** np.arange(7)[None, :, None]
    np.testing.assert_array_equal(tr, want)
    np.testing.assert_array_equal(fin, want[:, -1])


@pytest.mark.parametrize("switch", BACKENDS)
def test_per_step_inputs_known_answer(switch):
    with env(BVTHEORY_SIMD=switch):
        tr = rollout.trajectories(_halving("b", True), X0, [0.5], 5, inputs=np.ones((5, 5, 2)))
    k = np.arange(6)[None, :, None]
    np.testing.assert_array_equal(tr, X0[:, None, :] / 2.0**k + 2 * (1 - 1 / 2.0**k))


@pytest.mark.parametrize("switch", BACKENDS)
def test_groups_equal_one_call_per_parameter_vector(switch):
    """G parameter vectors on common start states (how the learner evaluates 2N + 1 weight
    vectors) give each vector's roll-out bit for bit, for any G (threads or not)."""
    P = np.array([[0.5], [0.25], [2.0], [1.0]])
    with env(BVTHEORY_SIMD=switch):
        st = _halving("c")
        grouped = rollout.final_states(st, X0, P, 4)
        singles = [rollout.final_states(st, X0, p, 4) for p in P]
        two = rollout.final_states(st, X0, P[:2], 4)
    assert grouped.shape == (4, 5, 2)
    for g in range(4):
        np.testing.assert_array_equal(grouped[g], singles[g])
    np.testing.assert_array_equal(two, grouped[:2])
    np.testing.assert_array_equal(grouped[2], X0 * 16.0)


def test_zero_steps_and_validation():
    st = _halving("d")
    np.testing.assert_array_equal(rollout.trajectories(st, X0, [0.5], 0), X0[:, None, :])
    np.testing.assert_array_equal(rollout.final_states(st, X0, [[0.5], [2.0]], 0), [X0, X0])
    with pytest.raises(ValueError, match="`x0`"):
        rollout.trajectories(st, np.zeros((3, 3)), [0.5], 2)
    with pytest.raises(ValueError, match="`params`"):
        rollout.trajectories(st, X0, [0.5, 1.0], 2)
    with pytest.raises(ValueError, match="`n_steps`"):
        rollout.trajectories(st, X0, [0.5], -1)
    with pytest.raises(ValueError, match="`inputs`"):
        rollout.trajectories(st, X0, [0.5], 2, inputs=np.ones((5, 2, 2)))
    with pytest.raises(ValueError, match="`inputs`"):
        rollout.trajectories(_halving("e", True), X0, [0.5], 2)
    with pytest.raises(TypeError, match="`step`"):
        rollout.kernel("step")


def test_returns_is_the_mean_running_integral():
    """x = (pose, acc) with acc' = acc + 1: after n steps the mean running integral is n."""
    x, p = ca.SX.sym("x", 4), ca.SX.sym("p", 1)
    st = Step(ca.Function("count", [x, p], [ca.vertcat(x[:3] * p[0], x[3] + 1)]), ("toy", "count"))
    np.testing.assert_array_equal(rollout.returns(st, X0[:3, :1].repeat(3, axis=1), [[1.0], [0.5]], 7), [7.0, 7.0])


def test_policy_and_fallback(monkeypatch):
    """One policy: SIMD unless switched off or unavailable; a step SIMD cannot translate falls
    back to the CasADi chunks with the same numbers."""
    monkeypatch.setattr(rollout, "_KERNELS", _cache.BoundedCache(rollout.MAX_KERNELS))
    on = compiled.jit_enabled() and simd.simd_available() and compiled.find_compiler() is not None
    with env(BVTHEORY_SIMD=None):
        assert rollout.backend() == ("simd" if on else "casadi")
        x, p = ca.SX.sym("x", 1), ca.SX.sym("p", 1)
        odd = Step(ca.Function("odd_floor", [x, p], [ca.floor(x * p[0])]), ("toy", "floor"))
        assert rollout.kernel(odd)[0] == "casadi"
        np.testing.assert_array_equal(rollout.final_states(odd, [[7.0]], [0.5], 2), [[1.0]])   # floor(floor(3.5)/2)
    with env(BVTHEORY_SIMD="off"):
        assert rollout.backend() == "casadi"


def test_kernel_cache_is_bounded_and_least_recently_used_goes_first():
    c = _cache.BoundedCache(2)
    built = []
    for k in ("a", "b", "a", "c", "b"):
        c.get(k, lambda k=k: built.append(k) or k.upper())
    assert built == ["a", "b", "c", "b"]        # "a" was used again, so "b" went first
    assert len(c) == 2 and set(c.keys()) == {"c", "b"}

"""bvtheory.sampling: the paper's start poses (section 2.2) and the source direction.

Known answers: the direction towards the source is atan2(ys - y, xs - x) in every quadrant
(the paper's arctan(y/x) - pi is right only for x > 0); positions fill the square, headings
stay within +-spread of that direction.
"""

import numpy as np
import pytest

import bvtheory as bv
from bvtheory.sampling import DEFAULT_HALF_WIDTH, HEADING_SPREAD, check_generator


@pytest.mark.parametrize("x, y, want", [(1.0, 0.0, np.pi), (0.0, 1.0, -np.pi / 2), (-1.0, 0.0, 0.0),
                                        (0.0, -2.0, np.pi / 2), (-1.0, -1.0, np.pi / 4)])
def test_source_direction_in_every_quadrant(x, y, want):
    assert bv.source_direction(np.array(x), np.array(y)) == pytest.approx(want, abs=1e-15)
    if x > 0:   # where the paper's formula holds
        assert bv.source_direction(np.array(x), np.array(y)) == pytest.approx(np.arctan(y / x) + np.pi)


def test_source_direction_towards_an_offset_source():
    assert bv.source_direction(np.array(3.0), np.array(1.0), source=(3.0, 4.0)) == pytest.approx(np.pi / 2)


def _wrap(a):
    return np.arctan2(np.sin(a), np.cos(a))


@pytest.mark.parametrize("source", [(0.0, 0.0), (2.0, -1.0)])
def test_poses_lie_in_the_square_and_face_the_source_within_the_spread(source):
    P = bv.sample_start_poses(np.random.default_rng(0), 4000, source=source)
    h = DEFAULT_HALF_WIDTH
    assert P.shape == (4000, 3)
    rel = P[:, :2] - source
    assert np.all(np.abs(rel) <= h)
    assert np.all(np.abs(rel).max(axis=0) > 0.99 * h)                 # the whole square is used
    dev = _wrap(P[:, 2] - bv.source_direction(P[:, 0], P[:, 1], source))
    assert np.all(np.abs(dev) <= HEADING_SPREAD + 1e-12)
    assert np.abs(dev).max() > 0.99 * HEADING_SPREAD
    assert abs(dev.mean()) < 0.05                                      # symmetric (4000 draws: std 0.014)


def test_same_seed_same_poses_and_a_generator_is_its_seed():
    a = bv.sample_start_poses(7, 5)
    np.testing.assert_array_equal(a, bv.sample_start_poses(np.random.default_rng(7), 5))
    assert not np.array_equal(a, bv.sample_start_poses(8, 5))


def test_spread_and_half_width_are_used():
    P = bv.sample_start_poses(1, 200, half_width=0.5, spread=0.0)
    assert np.all(np.abs(P[:, :2]) <= 0.5)
    np.testing.assert_allclose(P[:, 2], bv.source_direction(P[:, 0], P[:, 1]), atol=1e-15)


@pytest.mark.parametrize("kwargs, error, arg", [
    ({"n": 0}, ValueError, "`n`"), ({"n": 2.0}, ValueError, "`n`"), ({"n": True}, ValueError, "`n`"),
    ({"half_width": 0.0}, ValueError, "`half_width`"), ({"half_width": float("nan")}, ValueError, "`half_width`"),
    ({"spread": 4.0}, ValueError, "`spread`"), ({"spread": -0.1}, ValueError, "`spread`"),
])
def test_validation(kwargs, error, arg):
    args = {"n": 3, **kwargs}
    with pytest.raises(error, match=arg):
        bv.sample_start_poses(0, args.pop("n"), **args)


def test_check_generator():
    g = np.random.default_rng(0)
    assert check_generator("rng", g) is g
    with pytest.raises(TypeError, match="`rng` must be a numpy.random.Generator"):
        check_generator("rng", 0)

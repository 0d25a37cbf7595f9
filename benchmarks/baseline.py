"""The plain vectorised NumPy Euler roll-out a user would write (the benchmarks' baseline).

This is deliberately a *hand-written* copy of eqs. 2-3 with the inverse-square stimulus and a
Gaussian RBF, the one place in the project where the vehicle is typed by hand: it is the
reference the benchmark compares the generated, compiled path against, and
:mod:`benchmarks.run` checks that the two agree to 1e-9. Nothing in ``bvtheory`` or ``learn``
uses it. A second baseline, :func:`numpy_model_euler`, steps with the model's own lambdified
right-hand side (:meth:`bvtheory.Model.numpy_rhs`).
"""

from __future__ import annotations

from typing import Any

import numpy as np


def numpy_euler(poses0: np.ndarray, weights: np.ndarray, centres: np.ndarray, width: float, *, delta: float,
                d: float, g0: float, eta: float, dt: float, n_steps: int, with_return: bool = False) -> Any:
    """Euler roll-outs of the two-sensor model (eqs. 2-3), S = g0 / (1 + eta |x|^2),
    F(s) = sum_i w_i exp(-(s - c_i)^2 / (2 width^2)).

    Parameters
    ----------
    poses0 : ndarray, shape (m, 3)
    weights, centres : ndarray, shape (N,)
    width, delta, d, g0, eta, dt : float
    n_steps : int

    with_return : bool
        Also return the paper's reward-1 return: the mean over the poses of
        sum_k (S_L + S_R)(z_k) [v(z_k) > 0] dt.

    Returns
    -------
    ndarray, shape (m, n_steps + 1, 3), or (that, float) with ``with_return``
    """
    x, y, th = (poses0[:, i].copy() for i in range(3))
    out = np.empty((poses0.shape[0], n_steps + 1, 3))
    out[:, 0] = poses0
    inv = 1.0 / (2.0 * width**2)
    half = delta / 2.0
    total = np.zeros(poses0.shape[0])
    for k in range(n_steps):
        s, c = np.sin(th), np.cos(th)
        # e_p = (-sin, cos): right sensor x - (delta/2) e_p, left sensor x + (delta/2) e_p
        xr, yr = x + half * s, y - half * c
        xl, yl = x - half * s, y + half * c
        s_r = g0 / (1.0 + eta * (xr * xr + yr * yr))
        s_l = g0 / (1.0 + eta * (xl * xl + yl * yl))
        f_r = np.exp(-inv * (s_r[:, None] - centres) ** 2) @ weights
        f_l = np.exp(-inv * (s_l[:, None] - centres) ** 2) @ weights
        v, w = (f_r + f_l) / 2.0, (f_r - f_l) / d
        if with_return:
            total += np.where(v > 0, s_l + s_r, 0.0) * dt
        x, y, th = x + dt * v * c, y + dt * v * s, th + dt * w
        out[:, k + 1, 0], out[:, k + 1, 1], out[:, k + 1, 2] = x, y, th
    return (out, float(total.mean())) if with_return else out


def numpy_model_euler(model: object, params: np.ndarray, poses0: np.ndarray, dt: float, n_steps: int) -> np.ndarray:
    """Euler roll-outs with the model's generated NumPy right-hand side; (m, n_steps + 1, 3)."""
    out = np.empty((poses0.shape[0], n_steps + 1, 3))
    out[:, 0] = poses0
    z = poses0.copy()
    for k in range(n_steps):
        z = z + dt * model.numpy_rhs(z, params)  # type: ignore[attr-defined]
        out[:, k + 1] = z
    return out

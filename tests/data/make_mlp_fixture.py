"""Make the PyTorch fixtures of tests/test_mlp.py (run once; the tests themselves need no torch).

Trains two tiny networks ``nn.Sequential(Linear(1, 16), Tanh(), Linear(16, 16), Tanh(),
Linear(16, 1))`` in float64 on targets F(s) for s in [0, 4.5] and saves each ``state_dict`` the
documented way (:meth:`bvtheory.MLP.from_state_dict`): an ``.npz`` of plain arrays under the
``nn.Sequential`` names ``0.weight``, ``0.bias``, ``2.weight``, ... .

* ``mlp_pass.npz``: target 3.5 - s + 0.15 sin(2 s) (F' <= -0.7: passes (i)-(iii)); saved with an
  ``activations`` array.
* ``mlp_fail.npz``: target 3.5 - s + 0.5 sin(3 s) (F' = -1 + 1.5 cos(3 s) > 0 near s = 2.09:
  fails (iii)); saved WITHOUT ``activations``, so the default (tanh hidden, identity last) is used.
* ``mlp_reference.json``: torch's own F and dF/ds (autograd) of both nets at a few readings,
  the known answer for bvtheory's forward pass.

Run: ``python tests/data/make_mlp_fixture.py`` (needs ``pip install torch==2.13.0``).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import torch
from torch import nn

HERE = Path(__file__).resolve().parent
TARGETS = {"mlp_pass": lambda s: 3.5 - s + 0.15 * torch.sin(2 * s),
           "mlp_fail": lambda s: 3.5 - s + 0.5 * torch.sin(3 * s)}
#: Readings of the fit and of the reference values.
S_FIT = (0.0, 4.5, 200)
S_REF = [0.0, 0.3, 1.0, 2.09, 3.5, 4.0, 4.5]


def train(target, seed: int = 0, steps: int = 3000) -> nn.Sequential:
    torch.manual_seed(seed)
    net = nn.Sequential(nn.Linear(1, 16), nn.Tanh(), nn.Linear(16, 16), nn.Tanh(), nn.Linear(16, 1)).double()
    s = torch.linspace(*S_FIT, dtype=torch.float64).reshape(-1, 1)
    y = target(s)
    opt = torch.optim.Adam(net.parameters(), lr=1e-2)
    for _ in range(steps):
        opt.zero_grad()
        loss = ((net(s) - y) ** 2).mean()
        loss.backward()
        opt.step()
    print(f"final mse {loss.item():.2e}")
    return net


def main() -> None:
    torch.set_num_threads(1)
    ref = {"s": S_REF}
    for name, target in TARGETS.items():
        net = train(target)
        arrays = {k: v.detach().numpy() for k, v in net.state_dict().items()}
        if name == "mlp_pass":
            arrays["activations"] = np.array(["tanh", "tanh", "identity"])
        np.savez(HERE / f"{name}.npz", **arrays)
        s = torch.tensor(S_REF, dtype=torch.float64).reshape(-1, 1).requires_grad_(True)
        F = net(s)
        (dF,) = torch.autograd.grad(F.sum(), s)
        ref[name] = {"F": F.detach().numpy().ravel().tolist(), "dF": dF.numpy().ravel().tolist()}
    (HERE / "mlp_reference.json").write_text(json.dumps(ref, indent=1) + "\n")
    print(f"wrote {', '.join(TARGETS)} .npz and mlp_reference.json to {HERE}")


if __name__ == "__main__":
    main()

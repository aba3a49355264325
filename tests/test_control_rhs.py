"""The fused right-hand side of the closed loop equals the loop evaluated subsystem by subsystem.

:meth:`Controller.rhs` is what the integrators call: M and h only (Σ G^i cancels G), all virtual
points in one kinematics call. :meth:`Controller.evaluate` computes every τ^i of (32) with its
share of G and the plant's full (27); both must give the same θ̈, q̇ and Ḋ.
"""

from __future__ import annotations

import pytest
import torch
from conftest import CONFIGS

from vanet.app.config import load_config
from vanet.app.recipes.control_recipe import ControlConfig, build_controller


@pytest.mark.parametrize("name", ["fig12a", "fig12b", "fig12c", "fig14a", "iiwa14_control"])
def test_rhs_equals_the_subsystem_by_subsystem_loop(name):
    cfg = load_config(CONFIGS / f"{name}.yaml", ControlConfig)
    controller, theta0 = build_controller(cfg)
    m = theta0.shape[0]
    gen = torch.Generator().manual_seed(3)
    f64 = torch.float64
    # 16 states around the start, some far enough to press a joint stop (fig12a/fig14a have stops)
    theta = theta0 + 1.5 * torch.randn(16, m, generator=gen, dtype=f64)
    dtheta = torch.randn(16, m, generator=gen, dtype=f64)
    q = torch.randn(16, generator=gen, dtype=f64)
    y = torch.cat((theta, dtheta, q[:, None], torch.zeros(16, 1, dtype=f64)), -1)
    with torch.inference_mode():
        fused = controller.rhs(0.0, y)
        state = controller.evaluate(theta, dtheta, q)
    assert torch.equal(fused[:, :m], dtheta)
    # The two paths add the same terms in another order (G added and cancelled, or not at all;
    # Σ_i before or after J_v^iᵀ): float64 rounding on torques of ~1e2 N m through M⁻¹ of a
    # condition ~1e3 gives ~1e-11 here; 1e-9 relative leaves margin and would catch any dropped
    # or doubled term (those are O(1) relative).
    scale = 1.0 + state.ddtheta.abs().max()
    assert (fused[:, m : 2 * m] - state.ddtheta).abs().max() <= 1e-9 * scale
    assert torch.allclose(fused[:, 2 * m], state.dq, rtol=1e-12, atol=0.0)
    assert torch.allclose(fused[:, 2 * m + 1], state.dissipation, rtol=1e-9, atol=1e-12)

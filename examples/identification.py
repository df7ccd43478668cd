"""The dynamic regressor and the base parameters of the thesis robot (docs/identification.md)."""
import numpy as np

import rrrt_runtime as rrrt
from rrrt_runtime.model.regressor import random_states

robot = rrrt.preset("thesis-dynamics-servo")  # the thesis robot with joint friction
circle = rrrt.circle()

# tau = Y pi (+ the torques of an external platform force, none here)
Y = rrrt.regressor(robot, circle.p, circle.pd, circle.pdd)  # (samples, 3, 95)
pi = rrrt.dynamic_parameters(robot)
tau = rrrt.inverse_dynamics(robot, circle).tau
print(f"Y: {Y.shape[1]} x {Y.shape[2]} per sample; Y pi vs inverse_dynamics: "
      f"{np.abs(Y @ pi - tau).max() / np.abs(tau).max():.1e} (relative)")

base = rrrt.base_parameters(robot)
print(f"base parameters: {base.count} of {len(pi)}, {len(base.unidentifiable)} parameters act on no torque")
print(f"rank margin: least kept {base.margin[0]:.2g}, largest dropped {base.margin[1]:.2g}")
for name in ("leg1_Izz1", "leg1_Izz2", "m_platform"):
    print(f"  {base.expressions[base.base_names.index(name)]}")

# What a least-squares fit of noise-free torques at random states recovers: the base parameters.
P, PD, PDD = random_states(robot, 60, seed=1)
Y_b = base.base_regressor(rrrt.regressor(robot, P, PD, PDD)).reshape(-1, base.count)
fit, *_ = np.linalg.lstsq(Y_b, (rrrt.regressor(robot, P, PD, PDD) @ pi).ravel(), rcond=None)
print(f"fitted base parameters vs base.values(pi): {np.abs(fit - base.values(pi)).max():.1e}; "
      f"condition number of Y_b {np.linalg.cond(Y_b):.3g}")

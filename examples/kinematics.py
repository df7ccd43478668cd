"""Inverse and forward kinematics of the thesis robot (metres), and the Jacobian at one pose."""
import numpy as np

import rrrt_runtime as rrrt

robot = rrrt.preset("thesis-dynamics")
p = [0.2, 0.0, 1.0]  # platform centre, m

ik = rrrt.inverse_kinematics(robot, p)  # every branch of every leg
for leg in ik.legs:
    for b in leg.branches:
        print(f"leg {leg.leg} elbow {b.elbow:+d} wrist {b.wrist:+d}: theta1..5 = {np.degrees(b.q).round(3) + 0.0} deg")

theta1 = ik.actuated()  # elbow + on every leg
print(f"actuated angles: {np.degrees(theta1).round(4) + 0.0} deg")

# Forward kinematics from those angles lands on the same pose (damped Newton from a default guess).
fk = rrrt.forward_kinematics(robot, theta1)
print(f"FK: p = {fk.p.round(9) + 0.0} m, residual {fk.residual:.1e}, {fk.iterations} iterations")
print(f"IK/FK round trip error: {np.linalg.norm(fk.p - p):.1e} m")

# Every assembly mode of the same actuated angles, highest platform first.
modes = rrrt.forward_kinematics_all(robot, theta1)
print(f"{len(modes)} assembly modes, z = {[round(float(m.p[2]), 4) for m in modes]} m")

jac = rrrt.jacobian(robot, p)  # theta1_dot = J p_dot
print(f"Jacobian (rad/m):\n{jac.J.round(4) + 0.0}")

"""The model's CasADi functions in your own problem: the platform position at z = 1 m where the drives
hold the platform still with the least squared torque, and a derivative with respect to the design."""
import casadi as ca

import rrrt_runtime as rrrt

f = rrrt.functions(rrrt.preset("thesis-dynamics"))  # named casadi.Functions, the robot's parameters bound
print("functions:", ", ".join(sorted(f)))
print(f"ik: inputs {f['ik'].name_in()}, outputs {f['ik'].name_out()}")

opti = ca.Opti()
p = opti.variable(3)
still = f["inverse_dynamics"](p=p, pd=ca.DM.zeros(3), pdd=ca.DM.zeros(3), branch=rrrt.DEFAULT_BRANCH)
opti.minimize(ca.sumsqr(still["tau"]))
opti.subject_to([p[2] == 1.0, ca.sumsqr(p[:2]) <= 0.3 ** 2])
opti.set_initial(p, [0.1, 0.1, 1.0])
opti.solver("ipopt", {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes"})
best = opti.solve().value(p)
print(f"static sweet spot: p = {best.round(4)} m")

# Without a robot the parameters stay inputs: d tau / d params is one ca.jacobian away.
params = ca.MX.sym("params", len(rrrt.PARAMETER_NAMES))
tau = rrrt.functions()["inverse_dynamics"](p=best, pd=ca.DM.zeros(3), pdd=ca.DM.zeros(3), params=params,
                                           branch=rrrt.DEFAULT_BRANCH)["tau"]
dtau = ca.Function("dtau_dparams", [params], [ca.jacobian(tau, params)])
column = rrrt.PARAMETER_NAMES.index("m_platform")
sensitivity = dtau(rrrt.parameter_vector(rrrt.preset("thesis-dynamics"))).full()[:, column]
print(f"d tau / d m_platform at the sweet spot: {sensitivity.round(4)} N·m/kg")

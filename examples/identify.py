"""Dynamic identification (docs/identification.md): the base parameters of the thesis robot with
joint friction, from positions and torques measured along an exciting path, then checked on another."""

import numpy as np

import rrrt_runtime as rrrt

robot = rrrt.preset("thesis-dynamics-servo")  # the "true" robot the measurements come from
rng = np.random.default_rng(0)
sigma = 0.02  # N·m of torque noise, 1 µm of position noise


def measure(path):
    """Positions and torques as a robot would record them: noisy, without velocities or accelerations."""
    tau = rrrt.inverse_dynamics(robot, path).tau
    return path.p + rng.normal(0, 1e-6, path.p.shape), tau + rng.normal(0, sigma, tau.shape)


fit_path, held_out = rrrt.fourier_path(seed=1, duration=8.0), rrrt.fourier_path(seed=2, duration=8.0)
result = rrrt.identify(robot, fit_path.t, *measure(fit_path), physical=True)
print(f"{len(result.samples.t)} samples kept after the {result.samples.cutoff:g} Hz filter; "
      f"condition number {result.condition:.3g}; chi2/dof {result.residual_variance:.3f}")
true = result.base.values(rrrt.dynamic_parameters(robot))
for name in ("m_platform", "leg1_Izz1", "actuated_coulomb", "passive_viscous"):
    i = result.names.index(name)
    print(f"  {name:17} {result.values[i]:10.5f} ± {result.std_error[i]:.5f}   true {true[i]:10.5f}")
# Coulomb friction flips its sign faster than any filter passes: its coefficient comes out low (docs).
z = (result.values - true) / result.std_error
print(f"|error| <= 1 standard error for {np.mean(np.abs(z) <= 1):.0%} of the {result.base.count} (about 68 % expected)")

p, tau = measure(held_out)
s = rrrt.prepare_samples(held_out.t, p, tau)  # the same filter and decimation as the fit
for label, values in (("WLS", result.values), ("physical", result.physical.values)):
    e = s.tau - rrrt.predict(robot, values, result.base, s.p, s.pd, s.pdd)
    print(f"held-out torque residual RMS ({label}): {np.sqrt(np.mean(e ** 2)):.4f} N·m "
          f"(the filtered noise's {np.mean(result.sigma):.4f})")
print(f"least pseudo-inertia eigenvalue of the physical fit: {result.physical.least_eigenvalue.min():.2g} (> 0)")

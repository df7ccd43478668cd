"""Kinematic calibration: plan poses, measure a robot with per-leg errors (simulated), identify it, draw figures."""
import sys
from pathlib import Path

import numpy as np

import rrrt_runtime as rrrt
from rrrt_runtime.present.calibration_plots import FIGURES, calibration_figures

robot = rrrt.preset("thesis-dynamics")

# 25 poses in the workspace that maximise the observability index O1 (D-optimal).
plan = rrrt.calibration_poses(robot, 25)
print(f"planned {len(plan.p)} poses from {plan.candidates} candidates: O1 = {plan.o1:.4g}")

# The robot as built: every leg's lengths, angle and encoder zero about 1 mm / 1 mrad off, measured
# at the planned commanded angles with 10 µm noise per axis.
rng = np.random.default_rng(7)
names = ("L1", "L2", "L3", "R", "r", "phi", "theta1_offset")
built = robot.with_geometry(**{n: tuple(np.add(getattr(robot.geometry, n), rng.normal(0, 1e-3, 3))) for n in names})
p = np.array([rrrt.forward_kinematics(built, t, guess=g).p for t, g in zip(plan.theta1, plan.p)])
p += rng.normal(0, 1e-5, p.shape)

result = rrrt.calibrate(robot, plan.theta1, p, sigma=[1e-5] * 3)
print(f"position error RMS: before {result.rms(False) * 1e3:.3f} mm, after {result.rms() * 1e3:.4f} mm")
print(f"chi2/dof: {result.residual_variance:.3f}; rank {result.rank} of {len(result.parameters)}")
print("not identifiable (held at nominal):", ", ".join(u.describe() for u in result.unidentifiable))
for name in ("L1_1", "phi_2", "theta1_offset_3"):
    value, se = result.estimate_of({name: 1.0})
    truth = getattr(built.geometry, name[:-2])[int(name[-1]) - 1]
    print(f"{name}: identified {value:.6f} ± {se:.1e}, built {truth:.6f}")

# The calibrated robot, as `rrrt calibrate --output` writes it, reproduces the calibrated model.
calibrated = result.robot(robot)
fk = np.array([rrrt.forward_kinematics(calibrated, t, guess=g).p for t, g in zip(plan.theta1, result.p_after)])
print(f"calibrated robot's FK against the model: {np.abs(fk - result.p_after).max():.1e} m")

# The residuals against the poses; the parameters against the nominal and the robot as built (the truth).
paths = {name: Path(sys.argv[1] if len(sys.argv) > 1 else ".") / name for name in FIGURES}
print("figures:", ", ".join(p.name for p in calibration_figures(result, paths, truth=built)))

"""The reachable workspace W+ of the platform: volume, dexterity and the usable cylinder."""
import numpy as np

import rrrt_runtime as rrrt

robot = rrrt.preset("thesis-dynamics")  # lengths in m

ws = rrrt.workspace(robot, resolution=30, max_condition=10.0)  # a coarse grid: about a second
print(f"volume: {ws.volume:.4f} ± {ws.volume_error:.4f} m³")
print(f"bounding box: {ws.bounds[0].round(3)} .. {ws.bounds[1].round(3)} m")
print(f"z range on the base axis: {ws.z_axis.round(4)} m")
lo, median, hi = ws.condition
print(f"GCI (mean 1/κ over W+): {ws.gci:.4f}; κ min {lo:.3g}, median {median:.3g}, max {hi:.3g}")
if ws.cylinder is None:
    print("no usable cylinder with κ <= 10")
else:
    c = ws.cylinder
    print(f"usable cylinder: radius {c.radius:.3f} m, z {c.z_min:.3f}..{c.z_max:.3f} m, volume {c.volume:.4f} m³")

# Reachability, condition number and singularity measures at any points.
points = np.array([[0.0, 0.0, 1.0], [0.2, 0.0, 1.0], [0.0, 0.0, 3.0]])
m = rrrt.measures(robot, points)
for p, ok, kappa in zip(points, m.reachable, m.kappa):
    print(f"p = {p} m: reachable {bool(ok)}, κ = {kappa:.3f}")

# A region a design must cover (see the design tutorial): how many samples at 5 cm spacing.
region = rrrt.parse_region("cylinder:0.25:0.9:1.1")
print(f"{region.describe()}: {len(region.samples(0.05)[0])} samples at 0.05 m spacing")

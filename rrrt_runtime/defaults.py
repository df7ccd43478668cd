"""Defaults, each defined once: the library, the command line and the report read them from here.

Units: SI (m, s, rad) except where a name says otherwise.
"""
import math

#: Gravity in the base frame, z up (spec §6).
GRAVITY = (0.0, 0.0, -9.81)
#: No external force on the platform (spec §6).
PLATFORM_FORCE = (0.0, 0.0, 0.0)

#: Samples of a planned trajectory, evenly spaced, both ends included.
SAMPLES = 201
#: The thesis circle (spec §6): radius 0.2 m at z = 1 m, one revolution (ω = π rad/s) in 2 s.
CIRCLE = {"radius": 0.2, "height": 1.0, "omega": math.pi, "duration": 2.0}
#: Pick-and-place cycle: 25 mm up, 305 mm across, 25 mm down and back, 1 s, cycloidal law.
PICK_AND_PLACE = {"lift": 0.025, "span": 0.305, "height": 1.0, "cycle_time": 1.0, "law": "cycloidal"}

#: Design bounds of every parameter, m (the thesis searches L3 in [0.5, 1.5] m).
DESIGN_LOWER, DESIGN_UPPER = 0.5, 1.5
#: Design parameter of the thesis's search.
DESIGN_PARAMETERS = ("L3",)
#: Keep |cos θ2| ≤ 1 − this on every sample (away from the stretched or folded leg).
MARGIN_COS_THETA2 = 0.01
#: Keep |y_k| ≤ L3 − this on every sample, in the robot's length unit (away from |y_k| = L3).
MARGIN_Y = 0.01
#: Energy metric minimised by default (spec §7: drives that cannot regenerate).
METRIC = "positive"
#: Grid values reported beside a one-parameter optimum (1/100 of the range).
GRID_POINTS = 101
#: Designs scanned per parameter for IPOPT's starts (the thesis's own 0.1 m grid in 1-D).
SCAN_SAMPLES = 11

#: IPOPT iteration limit per start.
IPOPT_MAX_ITER = 500
#: IPOPT's optimality tolerance.
IPOPT_TOL = 1e-10
#: Damped-Newton iteration limit of the forward kinematics.
FK_MAX_ITER = 100

#: Warn when an energy's estimated integration error exceeds this fraction of it.
ENERGY_ERROR_WARN = 0.01
#: Fixed-point iterations allowed for a load-dependent joint friction.
FRICTION_MAX_ITER = 50
#: Gear ratios searched by the sizing (motor turns per joint turn).
GEAR_RATIO_RANGE = (1.0, 300.0)

#: Collocation intervals of a motion plan, and the most accepted (each adds a dynamics evaluation).
PLAN_INTERVALS = 50
PLAN_MAX_INTERVALS = 2000
#: A time-optimal plan starts from its reference motion at this duration, s.
PLAN_TIME_GUESS = 1.0
#: Shortest duration a time-optimal plan may take, s (keeps h = T / N away from zero).
PLAN_MIN_DURATION = 1e-3
#: IPOPT's optimality tolerance for motion plans.
PLAN_TOL = 1e-8

#: Monte Carlo samples of a tolerance analysis (the std then has a relative standard error of 1.6 %).
ACCURACY_SAMPLES = 2000
#: Points per axis of an accuracy or stiffness map on a workspace slice.
ACCURACY_GRID = 41
#: Stations along each link at which the internal loads are evaluated, both ends included.
LOAD_STATIONS = 41

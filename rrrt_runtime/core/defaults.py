"""Defaults, each defined once: the library, the command line and the report read them from here.

Units: SI (m, s, rad) except where a name says otherwise.
"""
import math
from typing import TypedDict

#: Gravity in the base frame, z up (spec §6).
GRAVITY = (0.0, 0.0, -9.81)
#: No external force on the platform (spec §6).
PLATFORM_FORCE = (0.0, 0.0, 0.0)

#: Samples of a planned trajectory, evenly spaced, both ends included: the circle's (the thesis's 201)
#: and the pick-and-place cycle's, whose jerk jumps at its corners: at 201 samples its energies'
#: integration error exceeds ENERGY_ERROR_WARN (1.3 % cycloidal, 1.7 % quintic), at 401 it is below.
SAMPLES = 201
PICK_AND_PLACE_SAMPLES = 401
#: The thesis circle (spec §6): radius 0.2 m at z = 1 m, one revolution (ω = π rad/s) in 2 s.
CIRCLE = {"radius": 0.2, "height": 1.0, "omega": math.pi, "duration": 2.0}
#: The pose of an analysis at one pose when none is given (rrrt accuracy, stiffness): the thesis
#: circle's centre, m.
POSE = (0.0, 0.0, CIRCLE["height"])


class PickAndPlace(TypedDict):
    """The pick-and-place cycle's defaults, by their parameters' names (trajectory.pick_and_place)."""

    lift: float
    span: float
    height: float
    cycle_time: float
    law: str


#: Pick-and-place cycle: 25 mm up, 305 mm across, 25 mm down and back, 1 s, cycloidal law.
PICK_AND_PLACE: PickAndPlace = {"lift": 0.025, "span": 0.305, "height": 1.0, "cycle_time": 1.0, "law": "cycloidal"}

#: Design bounds of every parameter, m (the thesis searches L3 in [0.5, 1.5] m).
DESIGN_LOWER, DESIGN_UPPER = 0.5, 1.5
#: Design parameter of the thesis's search.
DESIGN_PARAMETERS = ("L3",)
#: Keep |cos θ2| ≤ 1 − this on every sample (away from the stretched or folded leg).
MARGIN_COS_THETA2 = 0.01
#: Keep |y_k| ≤ L3 − this on every sample, in the robot's length unit (away from |y_k| = L3).
MARGIN_Y = 0.01
#: Keep |det| of the legs' unit force directions and Hooke axes ≥ this on every sample: torques
#: grow like 1/|det|, so designs beside a parallel singularity (where energy can look low at
#: hundreds of times the load) are not designs.
MARGIN_PARALLEL = 0.01
#: Energy metric minimised by default (spec §7: drives that cannot regenerate).
METRIC = "positive"
#: Grid values reported beside a one-parameter optimum (1/100 of the range).
GRID_POINTS = 101
#: Designs scanned per parameter for IPOPT's starts (the thesis's own 0.1 m grid in 1-D).
SCAN_SAMPLES = 11
#: With several parameters, Latin-hypercube designs scanned per parameter: each costs milliseconds
#: beside an IPOPT run's seconds, and feasible windows between singularities can be 2 % wide.
SCAN_POINTS_PER_PARAMETER = 200
#: Scanned designs within this fraction of every range of a better one lie in its valley: a second
#: IPOPT start from there would only find the same minimum (the Latin hypercube's spacing in 3-D is
#: about 0.12 of each range).
SCAN_VALLEY = 0.15

#: A multi-start search starts no IPOPT run after this many seconds, and cuts each run off there.
OPTIMIZE_TIME_BUDGET = 300.0
#: At most this many IPOPT starts per search.
OPTIMIZE_MAX_STARTS = 6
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
#: A plan's motion is evaluated at this many samples per collocation interval (a multiple of 4:
#: Simpson's rule on them and on every other one gives its energy and the energy's error), so that
#: what happens between the knots is reported too.
PLAN_DENSE_SAMPLES = 16
#: The demo's time-optimal pick-and-place bounds every drive torque to this, N·m: 3 % above the
#: 72.7 N·m peak of cycloidal moves through its corners in its 1 s cycle (drives sized for that
#: cycle), so the bound is active and the gain is what the same drives allow.
PLAN_DEMO_MAX_TORQUE = 75.0
#: Plans on this many intervals or more compile their NLP (once per structure, 10-30 s): the
#: interpreter takes about 0.15 s per interval per solve, the compiled NLP a tenth of that.
PLAN_COMPILE_INTERVALS = 20
#: Excitation trajectories (identify.excitation): the Fourier series' period, s, and harmonics (the
#: highest at 1.25 Hz), its samples over one period (both ends: the period closes), IPOPT starts.
EXCITATION_PERIOD = 4.0
EXCITATION_HARMONICS = 5
EXCITATION_SAMPLES = 81
EXCITATION_STARTS = 2
#: IPOPT iterations per start of an excitation (quasi-Newton steps: excitation's docstring says why).
EXCITATION_MAX_ITER = 100
#: Seconds for all of an excitation's IPOPT starts (`rrrt excite` with its defaults: about 45 s in all).
EXCITATION_TIME_BUDGET = 36.0
#: IPOPT's optimality tolerance for excitations (of the objective, a log of the condition number).
EXCITATION_TOL = 1e-6
#: The least platform height of an excitation's samples, m: above the base plane (W+, spec §8).
EXCITATION_MIN_HEIGHT = 0.01
#: Workspace grid: points along the longest side of the box around W+ (about 10^6 points).
WORKSPACE_RESOLUTION = 100
#: Boundary refinements of the workspace grid (each halves the cut cells' size; a third costs
#: four times the first two for a volume about twice as accurate).
WORKSPACE_LEVELS = 2
#: Largest condition number κ(J) of the usable workspace: velocities amplified at most tenfold
#: more in one direction than in another.
MAX_CONDITION = 10.0

#: Forward simulation (rrrt simulate): CasADi integrator plugin and its relative and absolute
#: tolerances (absolute: m and m/s of the platform state). Tight, because open loop the thesis
#: circle amplifies an error about 1000 times in 2 s; they cost under 2 s for it.
SIM_METHOD = "cvodes"
SIM_RTOL = 1e-10
SIM_ATOL = 1e-12
#: Gains of the closed-loop controllers, 1/s² and 1/s: critically damped (kd = 2 √kp), 20 rad/s.
SIM_KP = 400.0
SIM_KD = 40.0
#: Largest drive torque accepted from a torque file or a controller, N·m: beyond it the input is
#: surely in the wrong unit (no drive of a robot this size delivers it).
SIM_TORQUE_LIMIT = 1e6
#: Frames of an animation at most: the GIF stays small and quick to draw (~0.2 s a frame), the
#: motion readable.
ANIMATION_FRAMES = 60

#: Monte Carlo samples of a tolerance analysis (the std then has a relative standard error of 1.6 %).
ACCURACY_SAMPLES = 2000
#: Points per axis of an accuracy or stiffness map on a workspace slice.
ACCURACY_GRID = 41
#: Most Monte Carlo samples of a tolerance analysis: about 1.5 KB each, a million take 1.5 GB, 3 s.
ACCURACY_MAX_SAMPLES = 1_000_000
#: Most points per axis of an accuracy map: about 0.75 KB a point, 1500² points take 1.7 GB.
ACCURACY_MAX_GRID = 1500
#: Most points per axis of a stiffness map: about 0.6 ms a reachable point, 300² points take 55 s.
STIFFNESS_MAX_GRID = 300
#: Stations along each link at which the internal loads are evaluated, both ends included.
LOAD_STATIONS = 41
#: Most stations times trajectory samples of a link-load run: about 4 KB each, 500,000 take 2 GB.
LOAD_MAX_STATION_SAMPLES = 500_000
#: Default design bounds of a section dimension, m: from a thin-walled small tube to a stout bar.
SECTION_RANGE = (0.002, 0.1)
#: A tube's least wall, as a share of its outer diameter, where the bounds of a design allow thinner.
MIN_TUBE_WALL = 0.01

#: Sample spacing of a design's prescribed region, m (Cylinder.samples, Box.samples): the demo's
#: cylinder r 0.25 m, 0.2 m high gets 5 levels of 6 rings (98 points), 490 samples.
REGION_SPACING = 0.05
class DemoRegion(TypedDict):
    """The report's region design: a cylinder (m) and the design parameters with their bounds (m)."""

    radius: float
    z_min: float
    z_max: float
    parameters: tuple[str, ...]
    lower: tuple[float, ...]
    upper: tuple[float, ...]


#: The report's region design: the thesis circle and this cylinder (radius, z_min, z_max, m) with
#: L1, L2 and L3 free over these bounds, m.
DEMO_REGION: DemoRegion = {"radius": 0.25, "z_min": 0.9, "z_max": 1.1, "parameters": ("L1", "L2", "L3"),
               "lower": (0.2, 0.05, 0.5), "upper": (0.8, 0.5, 1.5)}

class DemoPareto(TypedDict):
    """The report's Pareto front: its problem (m) and NSGA-II's settings."""

    samples: int
    region: str
    region_spacing: float
    parameters: tuple[str, ...]
    lower: tuple[float, ...]
    upper: tuple[float, ...]
    objectives: tuple[str, ...]
    population: int
    generations: int
    seed: int


#: The report's Pareto front (docs/pareto.md's example): the drives' energy on the thesis circle
#: (this many samples) against the dexterity over a cylinder the robot must cover (its radius and
#: z range, m, sampled at this spacing, m), over L1 and L3 within these bounds, m. The population
#: and generations are the demo's few seconds (the docs' validation runs 40 and 25).
DEMO_PARETO: DemoPareto = {"samples": 41, "region": "cylinder:0.1:0.9:1.1", "region_spacing": 0.05,
                           "parameters": ("L1", "L3"), "lower": (0.2, 0.5), "upper": (0.8, 1.5),
                           "objectives": ("energy", "gci"), "population": 16, "generations": 12, "seed": 3}

#: Compiled design kernel (design_kernel.py): the trust box around a start is ± this fraction of
#: each parameter's range.
KERNEL_TRUST = 0.1
#: A constraint enters the smaller NLP at the sample where its linearisation is largest at each of
#: the trust box's corners, edge midpoints and centre, if g > −KERNEL_NEAR_ACTIVE × its scale there
#: (others join if the solution violates them).
KERNEL_NEAR_ACTIVE = 0.1
#: A term whose largest piece changes this often between IPOPT's iterates stops the solve: its
#: iterates cross a kink, and the term gets an epigraph slack for the next round.
KERNEL_FLIPS = 2
#: A slack starts this fraction of its term's largest magnitude above the term's largest piece
#: (inside its epigraph).
KERNEL_SLACK_PUSH = 0.05
#: IPOPT runs on the smaller NLP at most this many times per start, each with what the last broke.
KERNEL_MAX_ROUNDS = 8

#: Kinematic calibration (rrrt calibrate): the measurements' standard deviation on each axis when
#: none is given, m (a laser tracker's, about 10 µm at a metre), and the most LM iterations.
CALIBRATION_SIGMA = 1e-5
CALIBRATION_MAX_ITER = 100
#: Pose planning: candidate grid points along the longest side of the box around W+ (about 3000
#: in W+ for the thesis robot), its limit, the largest κ of a candidate, the most poses and the
#: exchange algorithm's passes at most.
CALIBRATION_GRID = 25
CALIBRATION_MAX_GRID = 80
CALIBRATION_MAX_CONDITION = 20.0
CALIBRATION_MAX_POSES = 10_000
CALIBRATION_PLAN_PASSES = 50


class DemoCalibration(TypedDict):
    """The report's calibration: its poses, the built robot's errors, the noise and their seed."""

    poses: int
    errors: float
    noise: float
    seed: int


#: The report's calibration (docs/calibration.md's figures, examples/calibration.py's setting): poses
#: planned, the built robot's errors (standard deviation, m on lengths and rad on angles), the
#: measurements' noise (m, every axis) and the seed of both.
DEMO_CALIBRATION: DemoCalibration = {"poses": 25, "errors": 1e-3, "noise": 1e-5, "seed": 7}

#: The default path's active set of a lazy constraint (a safety factor's stress entries): an entry
#: enters where its row is largest and within ACTIVE_SET_NEAR of its scale of active (others join where
#: the solution fails them); at most ACTIVE_SET_ROUNDS IPOPT runs per start.
ACTIVE_SET_NEAR = 0.1
ACTIVE_SET_ROUNDS = 8

#: Dynamic identification (rrrt identify): the zero-phase Butterworth low-pass applied in parallel
#: to the positions and torques when velocities or accelerations are derived, cut-off (Hz) and
#: order (of each pass; filtfilt doubles it). 20 Hz: about ten times an exciting trajectory's band
#: (harmonics up to a few Hz), Gautier's rule of thumb, so that the filter does not distort the
#: motion, nor much the Coulomb friction's sign changes, which no filter passes undistorted (on the
#: example's servo robot 10 Hz biases its coefficient twice as much); higher, the differentiated
#: position noise grows as fc².
IDENTIFY_CUTOFF = 20.0
IDENTIFY_FILTER_ORDER = 4
#: The physically consistent fit: IPOPT's most iterations, and the weight of its pull toward the
#: nominal robot's log-Cholesky variables (relative to χ² per unit change of every one): it fixes the
#: combinations the torques do not see, and moves the base parameters by far less than their
#: standard errors.
IDENTIFY_MAX_ITER = 1000
IDENTIFY_REGULARISATION = 1e-6

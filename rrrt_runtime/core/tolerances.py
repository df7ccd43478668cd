"""Numerical tolerances, each defined once with the reason for its value."""

#: |cos θ2| or |sin θ3| beyond 1 by more than this is unreachable: round-off of the closed form
#: stays near 1e-15, far below it.
REACH_TOL = 1e-12
#: Branches closer than this in cos θ2 (or sin θ3) are reported as merged (a singular pose): the
#: IK's angles are then only accurate to about its square root, 3e-5 rad.
SINGULAR_TOL = 1e-9
#: FK converged when max |F_k| / scale² is below this (F is a squared length): 100 ulp of the
#: squared lengths it subtracts.
FK_TOL = 1e-14
#: An FK solution whose unit-free direct or inverse measure (FKSolution) is below this is singular:
#: Newton stops about √FK_TOL robot sizes from a singular pose, where the measures are that small.
FK_SINGULAR = 10 * FK_TOL ** 0.5
#: A Jacobian whose 2-norm condition number exceeds this is reported singular: velocities lose
#: half of double precision's digits there.
JACOBIAN_SINGULAR_COND = 1e8
#: |dF_k/dθ1_k| below this times scale² is an inverse singularity: J is not formed there.
INVERSE_SINGULAR_TOL = 1e-12
#: Below this |det| of unit directions the closed-chain solve is singular: torques are unbounded
#: (they grow like 1/|det|, so 1e-6 means a million times the load).
PARALLEL_SINGULAR_TOL = 1e-6
#: Below this a singularity measure (|sin θ2|, |cos θ3|, a parallel |det|) is close enough to
#: zero to warn: torques there exceed a thousand times the load.
NEAR_SINGULAR = 1e-3
#: A column of the regressor stacked over random states whose distance from the span of the columns
#: before it is below this (unit-norm columns, |R_jj| of their QR) is dependent: exact dependencies
#: leave round-off near 1e-14, the weakest independent column of the thesis robot is at 0.009.
BASE_RANK_TOL = 1e-8
#: A base parameter's coefficient (of unit-norm columns) below this is the round-off of a zero.
BASE_COEFFICIENT_TOL = 1e-9
#: The base parameters' random poses keep |sin θ2|, |cos θ3| and the parallel closure measures at
#: least this far from zero: near a singularity Y grows without bound and its columns lose accuracy.
BASE_SAMPLE_MARGIN = 0.1
#: Constraint violation accepted as feasible: IPOPT's own tolerance (the margins are squared
#: dimensionless cosines or squared lengths).
FEASIBILITY_TOL = 1e-9
#: A design constraint within this (relative to its scale) of its bound is reported active: far
#: looser than the design's IPOPT tolerance (IPOPT_TOL), at whose solutions active constraints lie
#: within about 1e-12 of their bound.
ACTIVE_TOL = 1e-6
#: A metric that spans less than this (relative) over every feasible scanned design does not depend
#: on the design: the round-off of its sums over the samples stays near 1e-14.
FLAT_METRIC_TOL = 1e-12
#: Distinct FK assembly modes are farther apart than this times the robot's size.
FK_DISTINCT = 1e-6
#: An inertia tensor's asymmetry, negative eigenvalue or triangle-inequality excess below this
#: times its largest entry is round-off of the numbers written in a file.
INERTIA_TOL = 1e-12
#: A trajectory file whose velocities miss its positions by more than this (relative, corrected
#: trapezoidal rule, error O(h⁵)) is inconsistent: smooth motion at six samples per period stays
#: below 1e-3.
TRAJECTORY_VELOCITY_TOL = 1e-2
#: The same for accelerations against velocities (plain trapezoidal rule, error O(h³)): smooth
#: motion at six samples per period stays below 0.1.
TRAJECTORY_ACCELERATION_TOL = 0.2
#: A load-dependent friction has converged when the joint loads change by less than this
#: (relative to the largest, in N): its torques are then exact to about μ ρ times that.
FRICTION_TOL = 1e-12
#: The gear-ratio searches stop when the bracket spans less than this in log n: n to 1e-8 relative,
#: far below any gearbox's tolerance.
GOLDEN_TOL = 1e-8
#: Trajectories of a cycle join where one ends and the next starts within this times the robot's
#: size (position) and the cycle's top speed (velocity): far above the rounding of a CSV file's
#: numbers, far below any real gap.
JOIN_TOL = 1e-6
#: A mass matrix whose least eigenvalue is below this times its largest is not positive definite:
#: the forward dynamics' p̈ = M⁻¹ (Jᵀ τ − h) would keep fewer than four significant digits.
MASS_MATRIX_TOL = 1e-12
#: A platform stiffness matrix (6x6, SI) whose condition number exceeds this is singular: its
#: inverse keeps fewer than four significant digits in double precision.
STIFFNESS_SINGULAR_COND = 1e12
#: Larger magnitudes (of a robot's numbers, a trajectory's) overflow squared lengths and products of
#: the model in double precision.
MAX_MAGNITUDE = 1e100
#: Below this size (Geometry.scale) the squares of a robot's lengths, which the kinematics compares
#: (|p|², L1², ...), leave double precision's normal range (about 1e-308).
MIN_ROBOT_SIZE = 1e-150
#: Legs whose angles phi_k are within this (rad) of 120° apart bound the workspace by the hexagon of
#: their |y_k| ≤ L3_k strips (workspace grid box); others by each leg's reach alone.
LEG_SPACING_TOL = 1e-12

#: Kinematic calibration (identify.calibration). A direction of the column-scaled identification
#: Jacobian with a singular value below IDENTIFIABLE_RCOND of the largest is unidentifiable: the
#: structural ones (R_k and r_k together) sit at rounding, 1e-15; a direction this weak would have
#: a standard error 1e9 times the best-determined one's, no estimate at all.
IDENTIFIABLE_RCOND = 1e-9
#: LM stops when the χ² decrease its step predicts is below CALIBRATION_TOL times χ²/dof (the
#: step moves the parameters by about 1e-5 of their standard errors), or than CALIBRATION_FLOOR
#: times that where the data fit exactly (no noise).
CALIBRATION_TOL = 1e-10
CALIBRATION_FLOOR = 1e-20
#: LM's starting damping, in units of the column-scaled JᵀJ's diagonal (1), and the damping beyond
#: which no step lowers χ²: it is then at its minimum to rounding.
CALIBRATION_DAMPING = 1e-3
CALIBRATION_MAX_DAMPING = 1e16
#: Ridge of the pose plan's greedy start, relative to the candidates' mean information eigenvalue:
#: the first poses cannot give full rank, and their determinants must still compare.
PLAN_RIDGE = 1e-9
#: A swap of the exchange algorithm must raise log det by this at least (rounding must not make it cycle).
PLAN_GAIN_TOL = 1e-10

#: Dynamic identification: sample times closer to uniform than this fraction of their mean step
#: count as uniform sampling (the low-pass filter needs it); and the physically consistent fit starts
#: from the nominal links' pseudo-inertias plus IDENTIFY_NUDGE² of their scale (a slender rod's is
#: singular, and the log-Cholesky variables need a definite one).
IDENTIFY_UNIFORM_TOL = 0.01
IDENTIFY_NUDGE = 1e-2
#: IPOPT stops the physically consistent fit when χ² has changed by less than IDENTIFY_CHI2_CHANGE a
#: step for IDENTIFY_CHI2_STEADY steps running: far below one, χ²'s statistical resolution (on the
#: slender rods' boundary the last digits would crawl for thousands of steps).
IDENTIFY_CHI2_CHANGE = 0.01
IDENTIFY_CHI2_STEADY = 10

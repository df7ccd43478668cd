"""The model's CasADi functions, as public API: the same Functions the runtime evaluates.

`functions()` returns them with every parameter an input, so that a user can differentiate with
respect to the design too; `functions(robot)` binds the robot's parameters (its geometry, masses,
inertias, gravity, platform force, friction and drive), leaving the state and the branch as inputs.

Inputs and outputs (SI in dynamics; the robot's length unit in kinematics; angles in rad):

- `ik`: p (3), geom (18: GEOMETRY, each leg's L1, L2, L3, R, r and phi: L1_1, L1_2, L1_3, L2_1, ...,
  phi_3), branch (2x3: elbow and wrist sign per leg) -> q (3x5: θ1..θ5 per leg, the joints' true
  angles: these Functions know no encoder offset; NaN where unreachable), reach (3x2: sin θ3, cos θ2), status (3: 0
  unreachable or below the base (p3 ≤ 0: the mirror assembly, outside W+), 1 reachable, 2 singular).
- `jacobian`: p, theta1 (3), geom, wrist (3) -> J (3x3) with θ̇1 = J ṗ (rad per length unit).
- `fk_constraint`: p, theta1, geom, wrist -> F (3), dF_dp (3x3), dF_dtheta1 (3): F(p, θ1) = 0.
- `joint_motion`: p, pd, pdd (3, m, m/s, m/s²), geom, branch -> q, qd, qdd (3x5: rad, rad/s, rad/s²).
- `inverse_dynamics`: p, pd, pdd, params (dynamics.PARAMETER_NAMES), branch -> every output of
  dynamics.OUTPUTS (tau (3, N·m), power (3, W), reactions ...). With friction (bound for a robot
  that has it; `inverse_dynamics_friction` unbound): also friction (6, Friction.vector()) and
  load (3x5: |f| per joint for a load-dependent Coulomb part; zeros otherwise).
- `drive`: tau, qd1, qdd1 (3 each), drive (6, drives.DRIVE_NAMES) -> motor_torque, motor_speed,
  current, electrical_power (3 each); bound only for a robot with a drive.
- `energy_integrands`: tau (3), power (3) -> integrand (one per mechanical metric of
  energy.METRICS, in that order): integrate it over time for the energies.

>>> import casadi as ca
>>> from rrrt_runtime import DEFAULT_BRANCH, preset
>>> f = functions(preset("thesis-dynamics"))
>>> out = f["inverse_dynamics"](p=[0.2, 0, 1], pd=[0, 0, 0], pdd=[0, 0, 0], branch=DEFAULT_BRANCH)
>>> ca.DM(out["tau"]).shape
(3, 1)
"""
from collections.abc import Callable, Mapping
from typing import Any

import casadi as ca

from rrrt_runtime._generated.layout import BRANCH_SHAPE, GEOMETRY, LEGS

from ..core.errors import InputError, instance
from ..core.types import FloatArray
from . import assembly as model
from .drives import drive_function, drive_vector
from .dynamics import inverse_dynamics_function, parameter_vector
from .energy import integrand_function
from .robot import Robot


def _joint_motion() -> ca.Function:
    p, pd, pdd, geom, branch = (ca.SX.sym(n, *s) for n, s in (("p", (3,)), ("pd", (3,)), ("pdd", (3,)),
                                                               ("geom", (len(GEOMETRY),)), ("branch", BRANCH_SHAPE)))
    motion = model.leg_function("leg_joint_motion")
    legs = [motion(p, pd, pdd, model.leg_geometry(geom, k), branch[:, k]) for k in range(LEGS)]
    q, qd, qdd = (ca.horzcat(*(leg[i] for leg in legs)).T for i in range(3))
    return ca.Function("rrrt_joint_motion", [p, pd, pdd, geom, branch], [q, qd, qdd],
                       ["p", "pd", "pdd", "geom", "branch"], ["q", "qd", "qdd"])


def _bind(function: ca.Function, values: Mapping[str, FloatArray]) -> ca.Function:
    """`function` with the inputs named in `values` replaced by those constants (an SX Function again)."""
    free = [function.sx_in(i) for i in range(function.n_in()) if function.name_in(i) not in values]
    names = [function.name_in(i) for i in range(function.n_in()) if function.name_in(i) not in values]
    args: dict[str, ca.SX | ca.DM] = dict(zip(names, free), **{name: ca.DM(value) for name, value in values.items()})
    out = function.call(args)
    return ca.Function(function.name(), free, [out[n] for n in function.name_out()], names, function.name_out())


class BoundFunctions(dict[str, ca.Function]):
    """functions(robot): a dict whose missing entries say why the robot has none (InputError)."""

    def __init__(self, functions: Mapping[str, ca.Function], missing: dict[str, Callable[[], Any]]) -> None:
        super().__init__(functions)
        self.missing = missing  # {name: the check that refuses it}

    def __missing__(self, name: str) -> ca.Function:
        if name in self.missing:
            self.missing[name]()
        raise InputError(f"no function '{name}'; expected one of {', '.join(self)}")


def functions(robot: Robot | None = None) -> dict[str, ca.Function]:
    """The model's named CasADi Functions (see the module docstring for their inputs and outputs).

    Parameters
    ----------
    robot : Robot, optional
        Without it every parameter is an input; with it, the robot's are bound.

    Returns
    -------
    dict of str to casadi.Function
        The Functions by name. A robot's `inverse_dynamics` is missing without masses, and with a
        load-dependent friction, whose torques only the runtime's fixed point solves (a `load`
        input left at its default would silently drop it): asking for it raises the robot's own
        refusal.

    Raises
    ------
    InputError
        If `robot` is not a Robot, or on asking a bound robot for a function it has none of.
    """
    out = {
        "ik": model.robot_ik_above_base(),
        "jacobian": model.robot_jacobian(),
        "fk_constraint": model.robot_fk_constraint(),
        "joint_motion": _joint_motion(),
        "inverse_dynamics": inverse_dynamics_function(),
        "inverse_dynamics_friction": inverse_dynamics_function(friction=True),
        "drive": drive_function(),
        "energy_integrands": integrand_function(),
    }
    if robot is None:
        return out
    instance("robot", robot, Robot)
    geom = robot.geometry.vector()
    bound = {name: _bind(out[name], {"geom": geom}) for name in ("ik", "jacobian", "fk_constraint", "joint_motion")}
    bound["energy_integrands"] = out["energy_integrands"]
    missing: dict[str, Callable[[], Any]] = {}
    if robot.inertial is None:
        missing["inverse_dynamics"] = robot.require_inertial
    elif robot.friction is not None and robot.friction.load_dependent:
        missing["inverse_dynamics"] = lambda: robot.explicit_friction("a CasADi function of the state alone")
    else:
        params = {"params": parameter_vector(robot)}
        if robot.friction is None:
            bound["inverse_dynamics"] = _bind(out["inverse_dynamics"], params)
        else:
            bound["inverse_dynamics"] = _bind(out["inverse_dynamics_friction"],
                                              {**params, "friction": robot.friction.vector()})
    if robot.drive is not None:
        bound["drive"] = _bind(out["drive"], {"drive": drive_vector(robot.drive)})
    return BoundFunctions(bound, missing)

"""Catalogue drives in a design problem: the discrete choice of motor and gearbox (model.catalogue).

A choice is a pair of indices (motor, gearbox), the same parts on every leg. For a mixed-variable
search (pymoo: Integer variables for the pair, Real ones for the design parameters) each pair gives
a DesignProblem, `catalogue_problem(problem, catalogue, motor, gearbox)`, on which the continuous
part is evaluated as any other (`evaluate(p, x)`, `p.robot_at(x)`, IPOPT): its robot has the pair's
drive and its constraints keep the parts within their ratings (objectives.CatalogueDrive), which
the `cost` objective reads.
"""
from dataclasses import replace

from ..core.errors import InputError, instance
from ..model.catalogue import Catalogue
from ..model.robot import Robot
from .objectives import CatalogueDrive
from .optimize import DesignProblem


def catalogue_robot(robot: Robot, catalogue: Catalogue, motor_index: int, gearbox_index: int) -> Robot:
    """`robot` with motor `motor_index` and gearbox `gearbox_index` (0-based) of `catalogue` on every leg.

    Parameters
    ----------
    robot : Robot
        The robot; its drive's electrical set-up (regeneration, shared_bus) is kept, if it has one.
    catalogue : Catalogue
        The parts (model.catalogue.load_catalogue).
    motor_index, gearbox_index : int
        The chosen entries, 0-based in file order.

    Returns
    -------
    Robot
        The robot with Catalogue.drive(motor_index, gearbox_index) as its drive.

    Raises
    ------
    InputError
        If an argument is not of its kind or an index is out of range.

    Examples
    --------
    >>> from rrrt_runtime import preset
    >>> from rrrt_runtime.model.catalogue import example_catalogue
    >>> catalogue_robot(preset("thesis-dynamics"), example_catalogue(), 2, 1).drive.gear_ratio
    30.0
    """
    instance("robot", robot, Robot)
    instance("catalogue", catalogue, Catalogue)
    for where, index, entries in (("motor index", motor_index, catalogue.motors),
                                  ("gearbox index", gearbox_index, catalogue.gearboxes)):
        if isinstance(index, bool) or not isinstance(index, int):
            raise InputError(f"{where} must be an integer from 0 to {len(entries) - 1}, got {index!r}")
    return replace(robot, drive=catalogue.drive(motor_index, gearbox_index, robot.drive))


def catalogue_problem(problem: DesignProblem, catalogue: Catalogue, motor_index: int,
                      gearbox_index: int) -> DesignProblem:
    """`problem` with the catalogue drive (motor_index, gearbox_index) on its robot (catalogue_robot) and
    the parts' ratings as a constraint (objectives.CatalogueDrive, which replaces any such piece and the
    margins' own ratings, now the motor's).

    Parameters
    ----------
    problem : DesignProblem
        The design problem (no gear_ratio parameter: the gearbox fixes it).
    catalogue : Catalogue
        The parts.
    motor_index, gearbox_index : int
        The chosen entries, 0-based.

    Returns
    -------
    DesignProblem
        The problem of that choice; `cost` is one of its objectives if `metric` names it.

    Raises
    ------
    InputError
        As catalogue_robot, or if the problem takes the gear ratio as a design parameter.

    Examples
    --------
    >>> from rrrt_runtime import preset, circle
    >>> from rrrt_runtime.model.catalogue import example_catalogue
    >>> base = DesignProblem(preset("thesis-dynamics"), circle(samples=21))
    >>> catalogue_problem(base, example_catalogue(), 2, 1).robot.drive.rated_torque
    1.27
    """
    instance("problem", problem, DesignProblem)
    robot = catalogue_robot(problem.robot, catalogue, motor_index, gearbox_index)
    others = tuple(c for c in problem.constraints if not isinstance(c, CatalogueDrive))
    return replace(problem, robot=robot, margins=replace(problem.margins, ratings=False),
                   constraints=(*others, CatalogueDrive(catalogue, motor_index, gearbox_index)))

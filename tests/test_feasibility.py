"""The feasibility module (model/feasibility.py): the legs' states and the singularity measures
against the spec's closed forms, and one wording of a singular leg on every path that refuses one."""
import math

import numpy as np
import pytest

import rrrt_runtime as rrrt
from rrrt_runtime.analysis.forward import forward_dynamics_at
from rrrt_runtime.model import assembly
from rrrt_runtime.model.feasibility import (INVERSE_SINGULARITY, LegStatus, inverse_measures, leg_fault, regular,
                                            require_regular)


def _stretched(robot):
    """On the axis every leg has x_k = r - R, y_k = 0: stretched where x_k² + z² = (L1 + L2 + L3)² (spec §3)."""
    g = robot.geometry
    return [0.0, 0.0, math.sqrt((g.L1[0] + g.L2[0] + g.L3[0]) ** 2 - (g.r[0] - g.R[0]) ** 2)]


@pytest.mark.parametrize("where, expected", [("stretched", LegStatus.SINGULAR), ("regular", LegStatus.REACHABLE),
                                             ("beyond", LegStatus.UNREACHABLE), ("below", LegStatus.UNREACHABLE)])
def test_leg_status_at_closed_form_poses(thesis_dynamics, where, expected):
    g = thesis_dynamics.geometry
    p = {"stretched": _stretched(thesis_dynamics), "regular": [0.2, 0.0, 1.0],
         "beyond": [0.0, 0.0, 1.01 * (g.L1[0] + g.L2[0] + max(g.L3))], "below": [0.2, 0.0, -1.0]}[where]
    status = np.asarray(assembly.robot_ik_above_base()(p, g.vector(), np.ones((2, 3)))[2]).ravel()
    assert status.tolist() == [expected] * 3
    fault = leg_fault(status)
    if expected == LegStatus.REACHABLE:
        assert fault is None
    else:
        assert fault[0] == 0 and (("cannot reach" in fault[1]) == (expected == LegStatus.UNREACHABLE))
    ik = rrrt.inverse_kinematics_batch(thesis_dynamics, [p])
    assert regular(ik).tolist() == [expected == LegStatus.REACHABLE]


def test_inverse_measures_are_the_spec_closed_form(thesis_dynamics, np_model, random_data, rng):
    """|sin θ2| = sqrt(1 − cos²θ2) and |cos θ3| = sqrt(1 − (y_k / L3)²) of spec §3 at random poses."""
    P = random_data.poses(thesis_dynamics, 50, rng)
    sin2, cos3 = inverse_measures(rrrt.inverse_kinematics_batch(thesis_dynamics, P).q)
    for k in range(3):
        _, s3, c2 = np_model.leg_ik(P, np_model.leg_vector(thesis_dynamics.geometry, k))
        np.testing.assert_allclose(sin2[:, k], np.sqrt(1 - c2 ** 2), rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(cos3[:, k], np.sqrt(1 - s3 ** 2), rtol=1e-9, atol=1e-12)


def test_a_singular_leg_is_worded_alike_everywhere(thesis_dynamics):
    """The inverse and the forward dynamics refuse the stretched pose with the same words."""
    p = _stretched(thesis_dynamics)
    messages = []
    ik = rrrt.inverse_kinematics_batch(thesis_dynamics, [p])
    for refuse in (lambda: require_regular(ik, np.array([p]), lambda i: "the pose",
                                           lambda p: rrrt.inverse_kinematics(thesis_dynamics, p)),
                   lambda: forward_dynamics_at(thesis_dynamics, p, [0, 0, 0], [0, 0, 0])):
        with pytest.raises(rrrt.UnreachableError) as info:
            refuse()
        messages.append(str(info.value))
    assert all(f"leg 1 is singular ({INVERSE_SINGULARITY})" in m for m in messages), messages

"""The runtime changes no environment variable at import, and OpenMP's idle threads still wait
passively: libgomp, which reads OMP_WAIT_POLICY once when it loads, says so (OMP_DISPLAY_ENV)."""
import os
import subprocess
import sys

import pytest

SCRIPT = """
import os
before = dict(os.environ)
import numpy as np
import rrrt_runtime as rrrt
from rrrt_runtime.compute import batch
from rrrt_runtime.design import design_kernel, optimize, plan
from rrrt_runtime.export import c
assert dict(os.environ) == before, set(os.environ.items()) ^ set(before.items())
rrrt.inverse_kinematics_batch(rrrt.preset("thesis-dynamics"), np.tile([0.2, 0.0, 1.0], (5000, 1)))
print("libgomp loaded:", any("libgomp" in line for line in open("/proc/self/maps")))
"""


@pytest.mark.parametrize("given", [None, "ACTIVE"])
def test_wait_policy_set_where_openmp_loads(given):
    env = {k: v for k, v in os.environ.items() if k != "OMP_WAIT_POLICY"} | {"OMP_DISPLAY_ENV": "TRUE"}
    if given:
        env["OMP_WAIT_POLICY"] = given
    done = subprocess.run([sys.executable, "-c", SCRIPT], env=env, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    if "libgomp loaded: True" not in done.stdout:
        pytest.skip("no OpenMP library could be built here")
    assert f"OMP_WAIT_POLICY = '{given or 'PASSIVE'}'" in done.stderr

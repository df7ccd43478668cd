"""Type aliases shared by the annotations of every layer."""
import os
from typing import TYPE_CHECKING, TypeVar

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:  # CasADi is slow to import; only the checker needs it here
    import casadi as ca

#: A float array, the dtype of every numeric result.
FloatArray = NDArray[np.float64]
#: A file name as the caller may give it.
StrPath = str | os.PathLike[str]
#: A CasADi expression of either kind; one kind throughout a call.
Symbolic = TypeVar("Symbolic", "ca.SX", "ca.MX")

"""Type aliases shared by the annotations of every layer."""
import os

import numpy as np
from numpy.typing import NDArray

#: A float array, the dtype of every numeric result.
FloatArray = NDArray[np.float64]
#: A file name as the caller may give it.
StrPath = str | os.PathLike[str]

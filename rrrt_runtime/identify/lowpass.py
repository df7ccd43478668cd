"""A zero-phase Butterworth low-pass filter in NumPy: the design and the forward-backward filtering
of scipy.signal's butter and filtfilt (odd extension at the ends, the steady-state initial
conditions of lfilter_zi), for measured data. `import scipy.signal` alone takes about 1.5 s (it
imports scipy.stats and parses docstrings), more than `rrrt identify` spends on the fit; the tests
compare these with SciPy's.
"""
import math

import numpy as np

from ..core.types import FloatArray

#: Samples filtered by one matrix product (_lfilter).
BLOCK = 64


def butterworth(order: int, cutoff: float, rate: float) -> tuple[FloatArray, FloatArray]:
    """(b, a): the digital Butterworth low-pass of `order` with its -3 dB point at `cutoff` Hz, for
    samples at `rate` Hz (0 < cutoff < rate / 2): the analog prototype's poles, prewarped, through the
    bilinear transform (all zeros at z = −1), normalised to unit gain at DC."""
    warped = 4 * math.tan(math.pi * cutoff / rate)  # the analog cut-off for the bilinear transform at fs = 2
    poles = warped * -np.exp(1j * math.pi * np.arange(-order + 1, order, 2) / (2 * order))
    z_poles = (4 + poles) / (4 - poles)
    gain = warped ** order * np.real(1 / np.prod(4 - poles))
    return gain * np.real(np.poly(-np.ones(order))), np.real(np.poly(z_poles))


def filtfilt(b: FloatArray, a: FloatArray, x: FloatArray, padlen: int) -> FloatArray:
    """x (n, m) filtered forward and backward along axis 0 by b/a (zero phase, the magnitude
    squared), each end extended by `padlen` (< n) samples of its odd reflection, each pass started
    at the steady state of its first sample."""
    x = np.asarray(x, dtype=float)
    ext = np.concatenate([2 * x[:1] - x[padlen:0:-1], x, 2 * x[-1:] - x[-2:-padlen - 2:-1]])
    zi = _steady_state(b, a)
    y = _lfilter(b, a, ext, zi, ext[0])
    y = _lfilter(b, a, y[::-1], zi, y[-1])[::-1]
    return y[padlen:len(y) - padlen]


def _steady_state(b: FloatArray, a: FloatArray) -> FloatArray:
    """The direct-form-II-transposed state (order,) of a unit step's steady state (lfilter_zi)."""
    b, a = b / a[0], a / a[0]
    companion = np.diag(np.ones(len(a) - 2), -1)
    companion[0] = -a[1:]
    return np.linalg.solve(np.eye(len(a) - 1) - companion.T, b[1:] - a[1:] * b[0])


def _lfilter(b: FloatArray, a: FloatArray, x: FloatArray, zi: FloatArray, x0: FloatArray) -> FloatArray:
    """Direct form II transposed along axis 0 of x (n, m), the state starting at zi times x0 (m,):
    as its state space s' = A s + B x, y = C s + D x, BLOCK samples at a time (one matrix product
    a block instead of a Python step a sample)."""
    b, a = b / a[0], a / a[0]
    order = len(a) - 1
    A = np.diag(np.ones(order - 1), 1)  # the state shifts up ...
    A[:, 0] -= a[1:]  # ... and feeds back y = s_0 + b_0 x
    B = b[1:] - a[1:] * b[0]
    powers = [np.eye(order)]
    for _ in range(BLOCK):
        powers.append(A @ powers[-1])
    # y_k = C A^k s + Σ_{j<k} C A^(k-1-j) B x_j + D x_k, and the state after the block
    response = np.concatenate([[b[0]], [P[0] @ B for P in powers[:BLOCK - 1]]])  # impulse response h
    k = np.arange(BLOCK)
    lower = np.where(k[:, None] >= k, response[np.maximum(k[:, None] - k, 0)], 0.0)  # T[k, j] = h[k - j]
    free = np.array([P[0] for P in powers[:BLOCK]])  # O[k] = C A^k
    carry = np.array([powers[BLOCK - 1 - j] @ B for j in range(BLOCK)]).T  # M[:, j] = A^(L-1-j) B
    n = len(x)
    padded = np.concatenate([x, np.zeros((-n % BLOCK, x.shape[1]))])
    y = np.empty_like(padded)
    s = zi[:, None] * x0
    for start in range(0, len(padded), BLOCK):
        block = padded[start:start + BLOCK]
        y[start:start + BLOCK] = lower @ block + free @ s
        s = powers[BLOCK] @ s + carry @ block
    return y[:n]

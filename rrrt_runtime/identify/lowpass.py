"""A zero-phase Butterworth low-pass filter in NumPy, as scipy.signal's butter(output="sos") and
sosfiltfilt compute it: second-order sections (a transfer function's coefficients lose all accuracy
at low cut-offs), the ends extended by odd reflection, each pass started at the steady state of its
first sample. `import scipy.signal` alone takes about 1.5 s (it imports scipy.stats and parses
docstrings), more than `rrrt identify` spends on the fit; the tests compare these with SciPy's.
"""
import math

import numpy as np

from ..core.types import FloatArray

#: Samples a section filters by one matrix product (_BlockForm).
BLOCK = 64


def butterworth(order: int, cutoff: float, rate: float) -> FloatArray:
    """The digital Butterworth low-pass of `order` with its -3 dB point at `cutoff` Hz, for samples at
    `rate` Hz (0 < cutoff < rate / 2), as second-order sections (⌈order / 2⌉, 6): rows b0 b1 b2 1 a1
    a2, the gain in the first. The analog prototype's poles, prewarped, through the bilinear
    transform; all zeros at z = −1."""
    warped = 4 * math.tan(math.pi * cutoff / rate)  # the analog cut-off for the bilinear transform at fs = 2
    poles = warped * -np.exp(1j * math.pi * np.arange(-order + 1, order, 2) / (2 * order))
    z_poles = (4 + poles) / (4 - poles)
    gain = warped ** order * np.real(1 / np.prod(4 - poles))
    rows = []
    for p in z_poles[z_poles.imag > 0]:  # a conjugate pair: one section
        rows.append([1.0, 2.0, 1.0, 1.0, -2 * p.real, abs(p) ** 2])
    if order % 2:  # the real pole: a first-order section
        rows.append([1.0, 1.0, 0.0, 1.0, -z_poles[z_poles.imag == 0][0].real, 0.0])
    sos = np.array(rows)
    sos[0, :3] *= gain
    return sos


def filtfilt(sos: FloatArray, x: FloatArray, padlen: int) -> FloatArray:
    """x (n, m) filtered forward and backward along axis 0 by the sections (zero phase, the
    magnitude squared), each end extended by `padlen` (< n) samples of its odd reflection, each pass
    started at the steady state of its first sample."""
    x = np.asarray(x, dtype=float)
    y = np.concatenate([2 * x[:1] - x[padlen:0:-1], x, 2 * x[-1:] - x[-2:-padlen - 2:-1]])
    sections = [_BlockForm(section[:3], section[3:]) for section in sos]  # both passes use them
    for reverse in (False, True):
        y = y[::-1] if reverse else y
        level = y[0]  # each section's input at the steady state: the gain of those before times y[0]
        for section in sections:
            y, level = section(y, level), level * section.gain
        y = y[::-1] if reverse else y
    return y[padlen:len(y) - padlen]


class _BlockForm:
    """One second-order section (direct form II transposed, a[0] = 1) as its state space
    s' = A s + B x, y = C s + D x, over BLOCK samples at a time (one matrix product a block instead of
    a Python step a sample)."""

    def __init__(self, b: FloatArray, a: FloatArray) -> None:
        A = np.array([[-a[1], 1.0], [-a[2], 0.0]])  # the state shifts up and feeds back y = s_0 + b_0 x
        B = b[1:] - a[1:] * b[0]
        self.gain = b.sum() / a.sum()  # at DC
        self.steady = np.linalg.solve(np.eye(2) - A, B)  # s = A s + B: the state under a unit input
        powers = [np.eye(2)]
        for _ in range(BLOCK):
            powers.append(A @ powers[-1])
        # y_k = C A^k s + Σ_{j<k} C A^(k-1-j) B x_j + D x_k, and the state after the block
        response = np.concatenate([[b[0]], [P[0] @ B for P in powers[:BLOCK - 1]]])  # impulse response h
        k = np.arange(BLOCK)
        self.lower = np.where(k[:, None] >= k, response[np.maximum(k[:, None] - k, 0)], 0.0)  # T[k, j] = h[k - j]
        self.free = np.array([P[0] for P in powers[:BLOCK]])  # O[k] = C A^k
        self.carry = np.array([powers[BLOCK - 1 - j] @ B for j in range(BLOCK)]).T  # M[:, j] = A^(L-1-j) B
        self.advance = powers[BLOCK]

    def __call__(self, x: FloatArray, x0: FloatArray) -> FloatArray:
        """The section along axis 0 of x (n, m), its state starting at the steady state of a constant
        input x0 (m,)."""
        n = len(x)
        padded = np.concatenate([x, np.zeros((-n % BLOCK, x.shape[1]))])
        y = np.empty_like(padded)
        s = self.steady[:, None] * x0
        for start in range(0, len(padded), BLOCK):
            block = padded[start:start + BLOCK]
            y[start:start + BLOCK] = self.lower @ block + self.free @ s
            s = self.advance @ s + self.carry @ block
        return y[:n]

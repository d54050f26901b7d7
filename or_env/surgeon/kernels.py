"""Array kernels of the synthetic surgeon: smooth episodes, coloured noise, quaternions.

Plain functions over arrays (frames along axis 0); no state, no configuration.
"""

from __future__ import annotations

import numpy as np
from scipy.signal import lfilter


def smoothstep(x: np.ndarray) -> np.ndarray:
    """0 below 0, 1 above 1, the cubic ``3x^2 - 2x^3`` between."""
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def bumps(n: int, on, rise, off, fall, amp) -> np.ndarray:
    """Max over episodes of amp * rise-from(on) * fall-from(off); (n,) frames, 0 if no episode.

    ``on``/``off`` are frames, ``rise``/``fall`` frame counts (at least 1), all per episode or
    scalars.
    """
    on = np.atleast_1d(np.asarray(on, dtype=float))
    if on.size == 0:
        return np.zeros(n)
    t = np.arange(n, dtype=float)[None, :]
    rise, off, fall, amp = (np.broadcast_to(np.asarray(v, dtype=float), on.shape)[:, None]
                            for v in (rise, off, fall, amp))
    up = smoothstep((t - on[:, None]) / np.maximum(rise, 1.0))
    down = smoothstep((t - off) / np.maximum(fall, 1.0))
    return (amp * up * (1.0 - down)).max(axis=0)


def ar1(rng: np.random.Generator, n: int, k: int, rho: float) -> np.ndarray:
    """(n, k) unit-variance AR(1) noise with lag-one correlation rho."""
    white = rng.standard_normal((n, k)) * np.sqrt(1.0 - rho * rho)
    return lfilter([1.0], [1.0, -rho], white, axis=0)


def pink(rng: np.random.Generator, n: int, k: int) -> np.ndarray:
    """(n, k) unit-variance 1/f noise (spectral shaping of white noise)."""
    spec = np.fft.rfft(rng.standard_normal((max(n, 2), k)), axis=0)
    f = np.fft.rfftfreq(max(n, 2))
    f[0] = f[1] if f.size > 1 else 1.0
    x = np.fft.irfft(spec / np.sqrt(f)[:, None], n=max(n, 2), axis=0)[:n]
    return (x - x.mean(axis=0)) / (x.std(axis=0) + 1e-12)


def walk(rng: np.random.Generator, n: int, k: int, step_sd: float) -> np.ndarray:
    """(n, k) slow random-walk drift starting at 0."""
    return np.cumsum(rng.standard_normal((n, k)) * step_sd, axis=0)


def qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of quaternions (w, x, y, z) along the last axis."""
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack([aw * bw - ax * bx - ay * by - az * bz,
                     aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw], axis=-1)


def qaxis(axis: int, angle: np.ndarray) -> np.ndarray:
    """Quaternions of rotations by ``angle`` (rad) about coordinate axis 0, 1 or 2."""
    q = np.zeros(angle.shape + (4,))
    q[..., 0] = np.cos(angle / 2)
    q[..., 1 + axis] = np.sin(angle / 2)
    return q


def qrotate_inv(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate world vectors v (n, 3) into the sensor frame of orientations q (n, 4)."""
    qc = q * np.array([1.0, -1.0, -1.0, -1.0])
    vq = np.concatenate([np.zeros(v.shape[:-1] + (1,)), v], axis=-1)
    return qmul(qmul(qc, vq), q)[..., 1:]

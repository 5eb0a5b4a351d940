"""Desired motions x_pd(t) and force profiles f_d(t), sampled on a time grid.

Every motion builder returns ``(x, xd, xdd)`` of shape (N, k) with analytic
derivatives (only trajectories read from a file are differentiated
numerically); every force builder returns f_d of shape (N, m). Pure NumPy:
nothing here calls the Rust layer.
"""

from __future__ import annotations

from typing import Optional, Sequence, Tuple

import numpy as np

Arrays = Tuple[np.ndarray, np.ndarray, np.ndarray]


def time_grid(duration: float, dt: float) -> np.ndarray:
    """N = round(duration/dt) + 1 samples 0, dt, …, (N−1)·dt (the Simulation runs N−1 steps)."""
    steps = int(round(duration / dt))
    return np.arange(steps + 1) * dt


def _col(v, k: int) -> np.ndarray:
    return np.broadcast_to(np.asarray(v, dtype=float).reshape(-1), (k,)).astype(float)


def hold(t: np.ndarray, x0: Sequence[float]) -> Arrays:
    """x_pd = x0 for all t."""
    x0 = np.asarray(x0, dtype=float).reshape(1, -1)
    x = np.repeat(x0, len(t), axis=0)
    return x, np.zeros_like(x), np.zeros_like(x)


def sinusoid(t: np.ndarray, offset, amplitude, frequency, phase=0.0) -> Arrays:
    """x = offset + A sin(2π f t + φ), per coordinate (f in Hz, φ in rad)."""
    k = len(np.atleast_1d(offset))
    c, a, f, ph = (_col(v, k) for v in (offset, amplitude, frequency, phase))
    w = 2 * np.pi * f
    arg = np.outer(t, w) + ph
    return c + a * np.sin(arg), a * w * np.cos(arg), -a * w**2 * np.sin(arg)


def circle(t: np.ndarray, center, radius: float, frequency: float, phase: float = 0.0) -> Arrays:
    """Two coordinates on a circle: (c₀ + r cos(2πft + φ), c₁ + r sin(2πft + φ))."""
    c = _col(center, 2)
    w = 2 * np.pi * frequency
    arg = w * t + phase
    cs, sn = np.cos(arg), np.sin(arg)
    x = np.stack([c[0] + radius * cs, c[1] + radius * sn], axis=1)
    xd = np.stack([-radius * w * sn, radius * w * cs], axis=1)
    xdd = np.stack([-radius * w**2 * cs, -radius * w**2 * sn], axis=1)
    return x, xd, xdd


def min_jerk_profile(tau: np.ndarray) -> Arrays:
    """s(τ) = 10τ³ − 15τ⁴ + 6τ⁵ on τ ∈ [0, 1] and its first two τ-derivatives (clamped outside)."""
    tau = np.clip(tau, 0.0, 1.0)
    s = tau**3 * (10 - 15 * tau + 6 * tau**2)
    ds = 30 * tau**2 * (1 - tau) ** 2
    dds = 60 * tau * (1 - tau) * (1 - 2 * tau)
    return s, ds, dds


def line(t: np.ndarray, start, end, t0: float, T: float) -> Arrays:
    """From ``start`` to ``end`` with minimum-jerk timing over [t0, t0 + T]; holds outside."""
    a, b = np.asarray(start, float), np.asarray(end, float)
    s, ds, dds = min_jerk_profile((t - t0) / T)
    d = (b - a)[None, :]
    return a + s[:, None] * d, (ds / T)[:, None] * d, (dds / T**2)[:, None] * d


def minimum_jerk(t: np.ndarray, waypoints, times) -> Arrays:
    """Rest-to-rest minimum-jerk segments through ``waypoints`` reached at ``times``."""
    w = np.asarray(waypoints, float)
    tt = np.asarray(times, float)
    x, xd, xdd = hold(t, w[0])
    for i in range(len(w) - 1):
        T = tt[i + 1] - tt[i]
        xs, xds, xdds = line(t, w[i], w[i + 1], tt[i], T)
        sel = t >= tt[i]
        x[sel], xd[sel], xdd[sel] = xs[sel], xds[sel], xdds[sel]
    return x, xd, xdd


def from_samples(t: np.ndarray, t_file: np.ndarray, data: np.ndarray, k: int) -> Arrays:
    """Trajectory read from a file: columns ``t, x₁..x_k`` (derivatives by second-order
    finite differences on the file's own time grid, then interpolated: differentiating
    the piecewise-linear interpolant instead would give acceleration spikes at every
    sample) or ``t, x, ẋ, ẍ`` (3k + 1 columns, used as given). Times outside the
    file's range hold the end values."""
    cols = data.shape[1]

    def interp(block):
        return np.stack([np.interp(t, t_file, block[:, j]) for j in range(block.shape[1])], axis=1)

    if cols == 3 * k:
        return interp(data[:, :k]), interp(data[:, k : 2 * k]), interp(data[:, 2 * k :])
    if len(t_file) < 3:
        x = interp(data)
        return x, np.zeros_like(x), np.zeros_like(x)
    xd = np.gradient(data, t_file, axis=0, edge_order=2)
    xdd = np.gradient(xd, t_file, axis=0, edge_order=2)
    return interp(data), interp(xd), interp(xdd)


# ---------------------------------------------------------------- force profiles


def force_constant(t: np.ndarray, value, m: int) -> np.ndarray:
    return np.repeat(_col(value, m)[None, :], len(t), axis=0)


def force_ramp(t: np.ndarray, start, end, t0: float, T: float, m: int) -> np.ndarray:
    """Linear from ``start`` to ``end`` over [t0, t0 + T], constant outside."""
    s = np.clip((t - t0) / T, 0.0, 1.0)[:, None]
    a, b = _col(start, m), _col(end, m)
    return a + s * (b - a)


def force_step(t: np.ndarray, before, after, time: float, m: int) -> np.ndarray:
    sel = (t >= time)[:, None]
    return np.where(sel, _col(after, m), _col(before, m))


def force_sinusoid(t: np.ndarray, offset, amplitude, frequency, phase, m: int) -> np.ndarray:
    c, a, f, ph = (_col(v, m) for v in (offset, amplitude, frequency, phase))
    return c + a * np.sin(np.outer(t, 2 * np.pi * f) + ph)


def sphere_normal_euler(theta_psi: Arrays) -> Arrays:
    """ZYX Euler angles [α, β, γ] that point the tool z axis at a sphere's centre from
    the point of azimuth θ and elevation ψ: α = θ + π/2, β = 0, γ = −π/2 − ψ.

    With β = 0 the third column of Rz(α)Ry(β)Rx(γ) is
    [sin α sin γ, −cos α sin γ, cos γ] = −[cos ψ cos θ, cos ψ sin θ, sin ψ].
    The map is linear, so the derivatives are exact; β = 0 keeps W(Ψ) far from its
    singularity (cos β = 0), and for θ ∈ (−π, π/2), ψ ∈ (−π/2, π/2) the angles stay
    inside (−π, π), away from the wrap (a tool straight down would sit at γ = ±π).
    """
    x, xd, xdd = theta_psi
    z = np.zeros(len(x))
    e = np.stack([x[:, 0] + np.pi / 2, z, -np.pi / 2 - x[:, 1]], axis=1)
    ed = np.stack([xd[:, 0], z, -xd[:, 1]], axis=1)
    edd = np.stack([xdd[:, 0], z, -xdd[:, 1]], axis=1)
    return e, ed, edd

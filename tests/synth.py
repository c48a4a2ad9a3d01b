"""Test-only IF generator from the paper's signal model (eq. 3-5): two sideband tones per tag.

Each Rx channel n of chirp k (Tx index tx) receives, for every tag at position p (m),
    A cos(2 pi (f_m + f_b,n) t + phi_m + psi_n) + A cos(2 pi (f_m - f_b,n) t + phi_m - psi_n)
with tau_n = (|p - tx| + |p - rx_n|) / c, f_b,n = S tau_n + 2 v_r f0 / c, psi_n = 2 pi f0 tau_n
(the fundamental of the square wave only, no tau^2 term, position frozen during the chirp).
This is deliberately the pipeline's own first-order model: it checks the estimator, not physics.
"""

from __future__ import annotations

import numpy as np

from firmware_config.radar import C0


def tag_chirp(profile, positions_m, f_mod_hz, tx_index, t_s=0.0, *, amplitude=1.0, noise_std=0.0,
              velocities_mps=None, rng=None, phi_m=None, complex_sampling=None):
    """One chirp (n_rx, n_samples) for tags at ``positions_m`` (n_tags, 3) with frequencies ``f_mod_hz``."""
    rng = rng or np.random.default_rng(0)
    pos = np.atleast_2d(np.asarray(positions_m, dtype=float))
    fm = np.atleast_1d(np.asarray(f_mod_hz, dtype=float))
    amp = np.broadcast_to(np.asarray(amplitude, dtype=float), fm.shape)
    vel = np.zeros_like(pos) if velocities_mps is None else np.atleast_2d(velocities_mps)
    cplx = profile.complex_sampling if complex_sampling is None else complex_sampling
    n = profile.n_samples
    t = np.arange(n) / profile.sample_rate_hz
    tx = profile.tx_array()[tx_index]
    rx = profile.rx_array()
    out = np.zeros((profile.n_rx, n), dtype=complex if cplx else float)
    for p, v, f, a, i in zip(pos, vel, fm, amp, range(len(fm))):
        ph_m = (2 * np.pi * f * t_s if phi_m is None else phi_m[i])
        rhat = p / np.linalg.norm(p)
        vr = float(np.dot(v, rhat))
        for m, r in enumerate(rx):
            tau = (np.linalg.norm(p - tx) + np.linalg.norm(p - r)) / C0
            fb = profile.slope_hz_per_s * tau + 2 * vr * profile.f0_hz / C0
            psi = 2 * np.pi * profile.f0_hz * tau
            if cplx:
                # analytic beat times a real square-wave fundamental: tones at fb +- f_m
                out[m] += a * (np.exp(1j * (2 * np.pi * (fb + f) * t + psi + ph_m))
                               + np.exp(1j * (2 * np.pi * (fb - f) * t + psi - ph_m)))
            else:
                out[m] += a * (np.cos(2 * np.pi * (f + fb) * t + ph_m + psi)
                               + np.cos(2 * np.pi * (f - fb) * t + ph_m - psi))
    if noise_std > 0:
        if cplx:
            out += noise_std / np.sqrt(2) * (rng.standard_normal(out.shape) + 1j * rng.standard_normal(out.shape))
        else:
            out += noise_std * rng.standard_normal(out.shape)
    return out


def sph_to_xyz(range_m, az_deg, el_deg):
    """Radar-frame position from range, azimuth atan2(x, y) and elevation asin(z / R)."""
    az, el = np.radians(az_deg), np.radians(el_deg)
    return np.array([range_m * np.cos(el) * np.sin(az), range_m * np.cos(el) * np.cos(az), range_m * np.sin(el)])


def chirp_sequence(profile, trajectory, f_mod_hz, n_chirps, *, noise_std=0.0, amplitude=1.0, seed=0,
                   phi_m=None):
    """Chirps of the profile's Tx schedule (idle slots skipped) for tags on ``trajectory(t) -> (n_tags, 3)``.

    Returns (samples (K, n_rx, n), t_s (K,), tx (K,), truth (K, n_tags, 3) at mid-chirp).
    Tag velocity (for the Doppler term) is the finite difference of the trajectory.
    """
    rng = np.random.default_rng(seed)
    sched = [(i, t) for i, t in enumerate(profile.tx_schedule) if t >= 0]
    xs, ts, txs, truth = [], [], [], []
    k = 0
    cyc = 0
    half = 0.5 * profile.n_samples / profile.sample_rate_hz
    while k < n_chirps:
        for slot, tx in sched:
            if k >= n_chirps:
                break
            t0 = cyc * profile.cycle_s + slot * profile.chirp_period_s
            tm = t0 + half
            p = np.atleast_2d(trajectory(tm))
            v = (np.atleast_2d(trajectory(tm + 1e-4)) - np.atleast_2d(trajectory(tm - 1e-4))) / 2e-4
            xs.append(tag_chirp(profile, p, f_mod_hz, tx, t0, amplitude=amplitude, noise_std=noise_std,
                                velocities_mps=v, rng=rng, phi_m=phi_m))
            ts.append(t0)
            txs.append(tx)
            truth.append(p)
            k += 1
        cyc += 1
    return np.array(xs), np.array(ts), np.array(txs), np.array(truth)

"""Test-only FMCW IF synthesis from the dechirp equation (independent of localizer.simulate).

IF phase of a path of round-trip delay τ at fast time t within a chirp:
φ = 2π (f0 τ + S τ t - S τ²/2) (paper eq. 1, with the residual video phase), real cos(φ) or exp(jφ).
τ is evaluated per sample from the tag's trajectory p(t) = p0 + v t + a t²/2 (absolute time), so
Doppler, range migration and acceleration come out of the geometry, not from a formula.
"""

from __future__ import annotations

import numpy as np

C0 = 299_792_458.0


def square(t, f_hz, kind):
    """Tag modulation at absolute time t: 'ook' 0/1, 'bpsk' ±1, 'none' 1."""
    if kind == "none":
        return np.ones_like(t)
    s = np.where(np.sin(2 * np.pi * f_hz * t + 0.3) >= 0, 1.0, -1.0)
    return 0.5 * (1 + s) if kind == "ook" else s


def synth(profile, n_chirps, tags, clutter=(), noise=0.0, seed=0, t0=0.0, n_samples=None):
    """IF frame (n_chirps, n_rx, n_samples) for point tags and static clutter.

    tags: list of dicts with p0 (m, 3), v (m/s, 3), a (m/s², 3), amp, f_mod_hz, kind.
    clutter: list of (p (3,), amp). Chirp n starts at t0 + n * chirp_period_s with Tx from the schedule.
    """
    k = profile.n_samples if n_samples is None else n_samples
    fs, S, f0 = profile.sample_rate_hz, profile.slope_hz_per_s, profile.f0_hz
    active = [t for t in profile.tx_schedule if t >= 0]
    slots = [i for i, t in enumerate(profile.tx_schedule) if t >= 0]
    ns = len(profile.tx_schedule)
    txa, rxa = profile.tx_array(), profile.rx_array()
    tk = np.arange(k) / fs
    out = np.zeros((n_chirps, profile.n_rx, k), dtype=complex if profile.complex_sampling else float)
    tx_index = []
    for n in range(n_chirps):
        cyc, j = divmod(n, len(active))
        tn = t0 + (cyc * ns + slots[j]) * profile.chirp_period_s
        tx = txa[active[j]]
        tx_index.append(active[j])
        t = tn + tk
        paths = [(np.asarray(p, float)[None, :] + 0 * t[:, None], a, np.ones_like(t)) for p, a in clutter]
        for g in tags:
            p = (np.asarray(g["p0"], float)[None, :] + np.outer(t, g.get("v", (0, 0, 0)))
                 + 0.5 * np.outer(t ** 2, g.get("a", (0, 0, 0))))
            paths.append((p, g["amp"], square(t, g.get("f_mod_hz", 0.0), g.get("kind", "ook"))))
        for p, amp, m in paths:
            dt = np.linalg.norm(p - tx[None, :], axis=1)
            for r in range(profile.n_rx):
                tau = (dt + np.linalg.norm(p - rxa[r][None, :], axis=1)) / C0
                ph = 2 * np.pi * (f0 * tau + S * tau * tk - 0.5 * S * tau ** 2)
                sig = np.exp(1j * ph) if profile.complex_sampling else np.cos(ph)
                out[n, r] += amp * m * sig
    if noise > 0:
        rng = np.random.default_rng(seed)
        out += noise * rng.standard_normal(out.shape)
        if profile.complex_sampling:
            out += 1j * noise * rng.standard_normal(out.shape)
    return out, np.asarray(tx_index)


def polar(r, az_deg, el_deg=0.0):
    """Radar-frame point at range r (m), azimuth and elevation (deg)."""
    a, e = np.radians(az_deg), np.radians(el_deg)
    return np.array([r * np.sin(a) * np.cos(e), r * np.cos(a) * np.cos(e), r * np.sin(e)])

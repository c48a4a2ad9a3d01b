"""Benchmark of the DragonFly localization pipeline against the targets of issue 7.

Every figure is computed here from physical captures of ``localizer.simulate`` (exact geometry,
tau^2 term, harmonics, real sampling, noise, clutter, multipath, channel errors):

1. static tag at 7 m, 20 dB per-chirp SNR: range and azimuth RMSE vs the Cramér–Rao bound;
2. drone-like flight at ~7 m: median 3D error without impairments, with the scenario's
   impairments (floor bounce, 3 deg residual channel phase error, clutter), and with the floor
   bounce of a retro-directive lens tag (cross paths at ``--cross-gain``);
3. constant acceleration at 0.9x and 1.3x the eq. 11 limit: branch slips and recovery;
4. four tags: identity swaps;
5. speed: the paper's profile with 4 tags (per chirp, batched and one at a time), against the
   literal 16384 x 1024 zero-padded 2D FFT on the same chirps, with both accuracies;
6. memory: peak allocation while tracking captures of two lengths;
7. leak: how often the pipeline's leakage test fires (the chi-square test that switches a peak to the
   joint tone-and-leakage fit), on one clean tag at 20-60 dB and on the four-tag scene with and
   without its room clutter, next to the test's designed false-alarm rate.

Run from the worktree root: ``python benchmarks/bench_pipeline.py [--quick] [--workdir DIR]``.
Captures are cached in ``--workdir`` (simulation is the slow part).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # one core: no threaded BLAS behind numpy
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from firmware_config.radar import C0, get_profile  # noqa: E402
from localizer.bounds import chirp_bounds  # noqa: E402
from localizer.capture import CaptureReader  # noqa: E402
from localizer.evaluate import error_statistics  # noqa: E402
from localizer.elevation import ElevationTracker  # noqa: E402
from localizer.pipeline import Localizer, PipelineConfig, iter_track, track_capture, write_track_csv  # noqa: E402
from localizer.scenarios import Plane, make_scenario  # noqa: E402
from localizer.simulate import simulate_to_capture  # noqa: E402
from localizer.spectrum import zeropad_peaks  # noqa: E402


def capture(workdir: Path, key: str, make, duration_s: float, seed: int = 1) -> Path:
    path = workdir / f"{key}.h5"
    if not path.exists():
        t0 = time.perf_counter()
        simulate_to_capture(make(), path, seed=seed, duration_s=duration_s)
        print(f"  (simulated {key}: {duration_s:g} s of capture in {time.perf_counter() - t0:.0f} s)", flush=True)
    return path


def errors(fixes):
    est = np.array([[f.x_m, f.y_m, f.z_m] for f in fixes])
    tru = np.array([[f.truth_x_m, f.truth_y_m, f.truth_z_m] for f in fixes])
    ok = np.all(np.isfinite(est), axis=1) & np.all(np.isfinite(tru), axis=1)
    return est[ok], tru[ok]


def elevation_slips(fixes, threshold_deg: float = 3.0) -> int:
    """Runs of fixes whose elevation error exceeds ``threshold_deg`` (a slip costs >= 3.6 deg)."""
    est, tru = errors(fixes)
    el_e = np.degrees(np.arcsin(est[:, 2] / np.linalg.norm(est, axis=1)))
    el_t = np.degrees(np.arcsin(tru[:, 2] / np.linalg.norm(tru, axis=1)))
    bad = np.abs(el_e - el_t) > threshold_deg
    return int(np.sum(bad[1:] & ~bad[:-1]) + (1 if bad.size and bad[0] else 0))


def stats3d(fixes) -> tuple[float, float]:
    est, tru = errors(fixes)
    e = np.linalg.norm(est - tru, axis=1)
    return float(np.median(e)), float(np.percentile(e, 90))


def bench_static(wd: Path, quick: bool) -> dict:
    print("\n[1] static tag at 7 m (az 10 deg, el 5 deg), 20 dB per-chirp SNR, bench (no clutter)")
    dur = 0.6 if quick else 2.0
    path = capture(wd, "static20", lambda: make_scenario("bench", seed=1, distance_m=7.0, azimuth_deg=10.0,
                                                          elevation_deg=5.0, snr_db=20.0), dur)
    with CaptureReader(path) as r:
        fixes = track_capture(r)
        prof = r.profile
    tx, c = prof.tx_array(), prof.rx_array().mean(axis=0)
    p = np.array([f.truth_x_m for f in fixes]), np.array([f.truth_y_m for f in fixes]), np.array([f.truth_z_m for f in fixes])
    p = np.stack(p, axis=1)
    txk = tx[[f.tx_index for f in fixes]]
    r_true = 0.5 * (np.linalg.norm(p - txk, axis=1) + np.linalg.norm(p - c, axis=1))
    r_est = np.array([f.range_chirp_m for f in fixes])
    az_true = np.degrees(np.arctan2(p[:, 0], p[:, 1]))
    az_est = np.array([f.azimuth_deg for f in fixes])
    snr = float(np.median([f.snr_db for f in fixes]))
    b = chirp_bounds(prof, snr, 10.0, 5.0, sidebands_for_azimuth=2)
    rm_r = math.sqrt(np.mean((r_est - r_true) ** 2))
    rm_a = math.sqrt(np.mean((az_est - az_true) ** 2))
    print(f"  {len(fixes)} chirps, measured SNR {snr:.1f} dB")
    print(f"  range   RMSE {rm_r * 1e3:7.3f} mm   CRB {b.range_m * 1e3:7.3f} mm   ratio {rm_r / b.range_m:5.2f} (target <= 1.5)")
    print(f"  azimuth RMSE {rm_a:7.4f} deg  CRB {b.azimuth_deg:7.4f} deg  ratio {rm_a / b.azimuth_deg:5.2f} (target <= 1.5)")
    return {"fixes": fixes, "range_rmse_m": rm_r, "az_rmse_deg": rm_a, "crb": b, "path": path}


def bench_ti77(wd: Path, quick: bool) -> None:
    """A 77 GHz TI profile (awr1843-77ghz: 3 Tx, Tx1 elevated, TDM Tx0-Tx1-Tx2-Tx1): static and moving tag."""
    print("\n[ti77] awr1843-77ghz (AWR1843BOOST layout, virtual-array azimuth, elevated-Tx elevation), 20 dB, f_mod 1 MHz")
    dur = 0.3 if quick else 1.0
    cases = (("static at 5 m, az 10, el 5", "bench", dict(distance_m=5.0, azimuth_deg=10.0, elevation_deg=5.0)),
             ("constant velocity ~1.1 m/s from 5 m", "constant-velocity", dict(start_m=(-1.0, 5.0, 0.4))))
    for label, name, kw in cases:
        path = capture(wd, f"ti77-{name}", lambda: make_scenario(name, seed=1, radar="awr1843-77ghz", snr_db=20.0,
                                                                  f_mod_hz=1.0e6, **kw), dur)
        with CaptureReader(path) as r:
            fixes = track_capture(r)
            prof = r.profile
        st = error_statistics(fixes)
        med = lambda k: st[k]["median"]  # noqa: E731
        line = (f"  {label:38s} {len(fixes)} fixes: 3D median {med('3d_m') * 100:.2f} cm, range "
                f"{med('range_m') * 1e3:.2f} mm, azimuth {med('azimuth_deg'):.3f} deg, elevation {med('elevation_deg'):.3f} deg")
        if name == "bench":
            b = chirp_bounds(prof, float(np.median([f.snr_db for f in fixes])), 10.0, 5.0, sidebands_for_azimuth=2)
            line += f" (per-chirp CRB: range {b.range_m * 1e3:.3f} mm, azimuth over the 4 Rx {b.azimuth_deg:.3f} deg)"
        print(line, flush=True)


def bench_drone(wd: Path, quick: bool, cross_gain: float) -> None:
    dur = 3.0 if quick else 10.0
    print(f"\n[2] drone-like flight at ~7 m ({dur:g} s; speeds to 3 m/s, accelerations to 5 m/s^2)")
    cases = [("ideal (noise + ADC only)", "drone_ideal", lambda: make_scenario("drone-ideal", seed=1, duration_s=dur)),
             ("impaired: floor bounce (isotropic tag), 3 deg residual phase error, clutter, drone body", "drone_imp",
              lambda: make_scenario("drone", seed=1, duration_s=dur, floor_cross_path_gain=1.0))]

    def lens():
        sc = make_scenario("drone", seed=1, duration_s=dur)
        mp = tuple(Plane(point_m=p.point_m, normal=p.normal, reflection_coefficient=p.reflection_coefficient,
                         cross_path_gain=cross_gain) for p in sc.multipath)
        return sc.with_changes(multipath=mp)

    cases.append((f"impaired, lens-tag floor bounce (cross paths x{cross_gain:g})", f"drone_lens{cross_gain:g}", lens))
    for label, key, make in cases:
        path = capture(wd, key, make, dur)
        with CaptureReader(path) as r:
            fixes = track_capture(r)
        med, p90 = stats3d(fixes)
        print(f"  {label}: {len(fixes)} fixes, median 3D {med * 100:.1f} cm, p90 {p90 * 100:.1f} cm, "
              f"elevation slips {elevation_slips(fixes)}, exceptions {sum(f.exception for f in fixes)} "
              f"(target: median <= 12 cm, no slips)")


def bench_acceleration(wd: Path, quick: bool) -> None:
    prof = get_profile("dragonfly-24ghz")
    # the tracker's pi/2-rule limit: eq. 11 with the phase model's carrier f0 + B/2 (see ElevationTracker)
    a_max = ElevationTracker(wavelength_m=C0 / prof.center_frequency_hz, d_tx_m=0.0, tx_to_tx_s=prof.tx_to_tx_s,
                             doppler_s=0.0).branch_rule_max_acceleration_mps2
    print(f"\n[3] constant acceleration (pi/2-rule limit {a_max:.1f} m/s^2 at f0 + B/2, T_C = {prof.tx_to_tx_s * 1e3:.2f} ms)")
    for frac in (0.9, 1.3):
        a = frac * a_max
        path = capture(wd, f"accel{frac:g}", lambda: make_scenario("constant-acceleration", seed=1, accel_mps2=a,
                                                                    start_m=(0.5, 9.0, 0.3)), 0.7)
        with CaptureReader(path) as r:
            fixes = track_capture(r)
        est, tru = errors(fixes)
        el_e = np.degrees(np.arcsin(est[:, 2] / np.linalg.norm(est, axis=1)))
        el_t = np.degrees(np.arcsin(tru[:, 2] / np.linalg.norm(tru, axis=1)))
        err = np.abs(el_e - el_t)
        bad = np.nonzero(err > 1.0)[0]
        last_bad = (fixes[bad[-1]].t_s if bad.size else float("nan"))
        med, _ = stats3d(fixes)
        print(f"  {frac:g} x a_max = {a:.1f} m/s^2: median 3D {med * 100:.1f} cm, elevation slips "
              f"{elevation_slips(fixes)}, exceptions {sum(f.exception for f in fixes)}, "
              f"chirps with |el err| > 1 deg: {bad.size}" + (f" (last at t = {last_bad:.3f} s)" if bad.size else ""))


def bench_four_tags(wd: Path, quick: bool) -> Path:
    dur = 2.0 if quick else 5.0
    print(f"\n[4] four tags at ~4 m moving at once ({dur:g} s)")
    path = capture(wd, "four", lambda: make_scenario("four-tags", seed=1, duration_s=dur), dur)
    with CaptureReader(path) as r:
        fixes = track_capture(r)
        ids = [str(i) for i in r.truth_tag_ids]
        n_chirps = len(r)
    # a swap: a fix nearer to another tag's truth than to its own
    by_chirp: dict[int, dict[str, np.ndarray]] = {}
    for f in fixes:
        by_chirp.setdefault(f.chirp_index, {})[f.tag] = np.array([f.truth_x_m, f.truth_y_m, f.truth_z_m])
    swaps = 0
    for f in fixes:
        p = np.array([f.x_m, f.y_m, f.z_m])
        if not np.all(np.isfinite(p)):
            continue
        d = {t: np.linalg.norm(p - q) for t, q in by_chirp[f.chirp_index].items()}
        if min(d, key=d.get) != f.tag:
            swaps += 1
    per = {t: sum(1 for f in fixes if f.tag == t) for t in ids}
    med, p90 = stats3d(fixes)
    print(f"  {n_chirps} chirps; fixes per tag {per}; median 3D {med * 100:.1f} cm, p90 {p90 * 100:.1f} cm; "
          f"identity swaps {swaps} (target 0)")
    return path


def static_errors(fixes, prof, az_deg: float = 10.0, el_deg: float = 5.0) -> dict:
    """Range (Doppler-corrected chirp range) and azimuth RMSE of a static tag, with the CRB at its true SNR."""
    tx, c = prof.tx_array(), prof.rx_array().mean(axis=0)
    p = np.stack([[f.truth_x_m, f.truth_y_m, f.truth_z_m] for f in fixes])
    txk = tx[[f.tx_index for f in fixes]]
    r_true = 0.5 * (np.linalg.norm(p - txk, axis=1) + np.linalg.norm(p - c, axis=1))
    az_true = np.degrees(np.arctan2(p[:, 0], p[:, 1]))
    rm_r = math.sqrt(np.mean((np.array([f.range_chirp_m for f in fixes]) - r_true) ** 2))
    rm_a = math.sqrt(np.mean((np.array([f.azimuth_deg for f in fixes]) - az_true) ** 2))
    return {"range_rmse_m": rm_r, "az_rmse_deg": rm_a}


CLUTTER_CASES = [
    # key, label, clean scenario (name, options), cluttered scenario, duration (s) full / quick, static?
    ("static", "static tag at 7 m, 20 dB", ("bench", dict(distance_m=7.0, azimuth_deg=10.0, elevation_deg=5.0,
                                                          snr_db=20.0, f_mod_hz=68e3)), ("clutter-static", {}),
     (2.0, 0.6), True),
    ("large", "static tag at 7 m, 50 dB, 1e3-1e4 m^2 at 1-3 m", ("bench", dict(distance_m=7.0, azimuth_deg=10.0,
                                                                               elevation_deg=5.0, snr_db=50.0,
                                                                               f_mod_hz=68e3)),
     ("clutter-large", {}), (1.0, 0.4), True),
    ("drone", "drone at ~7 m, 20 dB", ("drone", dict(snr_db=20.0, f_mod_hz=68e3)), ("clutter-drone", {}), (5.0, 2.0), False),
    ("accel", "constant acceleration 0.9 x eq. 11", ("constant-acceleration", dict(accel_mps2=15.0, start_m=(0.5, 9.0, 0.3),
                                                                                 f_mod_hz=68e3)),
     ("clutter-accel", {}), (0.8, 0.8), False),
    ("approach", "approach along boresight 30 m -> 6 m", ("approach", dict(f_mod_hz=68e3)), ("clutter-approach", {}),
     (6.0, 2.0), False),
    ("four", "four tags over the band", ("four-tags-band", {}), ("clutter-four-tags", {}), (3.0, 1.5), False),
]


def bench_clutter(wd: Path, quick: bool) -> list[dict]:
    """The issue-16 cases with strong co-polarized static clutter next to their clean versions."""
    from localizer.scenarios_clutter import clutter_to_tag_db

    print("\n[7] strong co-polarized static clutter (post-FFT peak per channel 40 dB above the tag after the IF high-pass; "
          "68 kHz tags; harsh front end, localizer.frontend.HARSH) vs clean; cluttered captures with the current and the old fit")
    print(f"  {'case':<44} {'clutter':>8} {'median 3D':>10} {'p90 3D':>8} {'slips':>6} {'fixes':>6} "
          f"{'range/CRB':>9} {'az/CRB':>7}")
    rows = []
    import functools

    import localizer.pipeline as pl

    orig = pl.measure_peaks
    for key, label, clean, clut, (dur, qdur), static in CLUTTER_CASES:
        d = qdur if quick else dur
        # the cluttered capture twice: the current fit, and the old unwindowed fit (no leakage model)
        runs = (("clean", clean, 12), ("clutter", clut, 12), ("clutter, old fit", clut, 0))
        for which, (name, opts), span in runs:
            tag = "clutter" if which.startswith("clutter") else which
            path = capture(wd, f"c16h_{key}_{tag}_{d:g}", lambda: make_scenario(name, seed=1, duration_s=d, **opts), d)
            pl.measure_peaks = functools.partial(orig, leakage_span=span)
            try:
                with CaptureReader(path) as r:
                    fixes = track_capture(r)
                    prof = r.profile
            finally:
                pl.measure_peaks = orig
            ratio = clutter_to_tag_db(make_scenario(name, seed=1, duration_s=d, **opts))
            med, p90 = stats3d(fixes) if fixes else (math.nan, math.nan)
            row = {"case": key, "which": which, "median_3d_m": med, "p90_3d_m": p90, "n_fixes": len(fixes),
                   "slips": elevation_slips(fixes) if fixes else -1, "clutter_to_tag_db": ratio}
            extra = ""
            if static and fixes:
                snr_true = float(opts.get("snr_db", 20.0 if key == "static" else 50.0))
                b = chirp_bounds(prof, snr_true, 10.0, 5.0, sidebands_for_azimuth=2)
                e = static_errors(fixes, prof)
                row.update(e, range_crb_ratio=e["range_rmse_m"] / b.range_m, az_crb_ratio=e["az_rmse_deg"] / b.azimuth_deg)
                extra = f" {row['range_crb_ratio']:9.2f} {row['az_crb_ratio']:7.2f}"
            rows.append(row)
            print(f"  {label + ' (' + which + ')':<44} {ratio:8.1f} {100 * med:8.1f} cm {100 * p90:6.1f} cm "
                  f"{row['slips']:6d} {len(fixes):6d}{extra}", flush=True)
    return rows


def bench_speed(four: Path, static: dict, repeat: int = 5) -> dict:
    """Per-chirp CPU time, as ratios to the bare rfft of the same chirps measured in the same run.

    The machine may be shared: every figure is measured ``repeat`` times, interleaved (rfft,
    batched, one at a time, rfft, ...), and the best and the median are printed; the targets of
    issue 16 item 6 are on the best ratio (batched <= 3 x the bare rfft, one chirp at a time <= 1 ms).
    """
    print(f"\n[5] speed on one core, paper profile (4096 real samples x 8 Rx), 4 tags ({repeat} interleaved runs)")
    with CaptureReader(four) as r:
        ch = r.read(0, min(len(r), 512))
        prof, plan = r.profile, r.plan
        cal, tcal = r.calibration, r.tx_calibration
    x, t, tx = ch.samples, ch.t_s, ch.tx_index
    n = x.shape[0]
    m = min(n, 200)
    import scipy.fft as sfft
    xf = x.astype(np.float32)
    bare_l, batch_l, batch_wall_l, single_l, single_wall_l = [], [], [], [], []
    load0 = os.getloadavg()
    for _ in range(repeat):
        c0 = time.process_time()  # the bare rfft of the same chirps (128 at a time), the unit of the targets
        for _k in range(3):
            for a in range(0, n, 128):
                sfft.rfft(xf[a:a + 128], axis=-1)
        bare_l.append((time.process_time() - c0) / (3 * n))
        loc = Localizer(prof, plan, PipelineConfig(), calibration=cal, tx_calibration=tcal)
        w0, c0 = time.perf_counter(), time.process_time()
        for a in range(0, n, 128):
            loc.process_block(x[a:a + 128], t[a:a + 128], tx[a:a + 128])
        loc.flush()
        batch_l.append((time.process_time() - c0) / n)
        batch_wall_l.append((time.perf_counter() - w0) / n)
        loc = Localizer(prof, plan, PipelineConfig(), calibration=cal, tx_calibration=tcal)
        w0, c0 = time.perf_counter(), time.process_time()
        for i in range(m):
            loc.process_chirp(x[i], t[i], tx[i])
        single_l.append((time.process_time() - c0) / m)
        single_wall_l.append((time.perf_counter() - w0) / m)
    load1 = os.getloadavg()
    bare_a, batch_a, single_a = np.array(bare_l), np.array(batch_l), np.array(single_l)
    r_batch, r_single = batch_a / bare_a, single_a / bare_a  # ratios within each run
    best, bare = float(batch_a.min()), float(bare_a.min())
    chirp_s = prof.chirp_duration_s
    print(f"  (machine load average {load0[0]:.1f} at the start, {load1[0]:.1f} at the end, on {os.cpu_count()} cores; "
          "CPU time of this process is the one-core figure, wall time in brackets; best / median of the runs)")
    print(f"  bare rfft of the same chirps (float32, 128 at a time): {bare * 1e3:.3f} / {np.median(bare_a) * 1e3:.3f} ms per chirp")
    print(f"  interpolated pipeline, batched (128 chirps): {best * 1e3:.3f} / {np.median(batch_a) * 1e3:.3f} ms per chirp "
          f"[{min(batch_wall_l) * 1e3:.3f}] = {r_batch.min():.2f} / {np.median(r_batch):.2f} x the bare rfft "
          f"(target <= 3), {chirp_s / best:.1f}x real time")
    print(f"  interpolated pipeline, one chirp at a time (live): {single_a.min() * 1e3:.3f} / {np.median(single_a) * 1e3:.3f} "
          f"ms per chirp [{min(single_wall_l) * 1e3:.3f}] = {r_single.min():.1f} / {np.median(r_single):.1f} x the bare "
          f"rfft (target <= 1 ms), {chirp_s / single_a.min():.1f}x real time")
    result = {"bare_s": bare_l, "batched_s": batch_l, "single_s": single_l, "load": (load0[0], load1[0])}
    # the literal zero-padded 2D FFT on the static 20 dB chirps, same detection windows
    with CaptureReader(static["path"]) as r:
        chs = r.read(0, 12)
        loc = Localizer(r.profile, r.plan, calibration=r.calibration)
        wins = loc._tag_windows()
        d_rx = float(r.profile.rx_array()[1, 0] - r.profile.rx_array()[0, 0])
        prof_s = r.profile
    times, rr, aa = [], [], []
    tx_a, c = prof_s.tx_array(), prof_s.rx_array().mean(axis=0)
    for i in range(chs.n_chirps):
        t0 = time.process_time()
        pk = zeropad_peaks(chs.samples[i], wins, d_rx, loc.wavelength, prof_s.sample_rate_hz, calibration=loc.cal)
        times.append(time.process_time() - t0)
        p = chs.truth_pos_m[i, 0]
        r_true = 0.5 * (np.linalg.norm(p - tx_a[chs.tx_index[i]]) + np.linalg.norm(p - c))
        rr.append(0.5 * (pk.f_up_hz[0, 0] - pk.f_lo_hz[0, 0]) * loc.range_per_hz - r_true)
        u_true = (p[0] - c[0]) / np.linalg.norm(p - c)
        aa.append(pk.u_up[0, 0] - u_true)
    tz = float(np.median(times))
    rm_zr = math.sqrt(np.mean(np.square(rr)))
    b = static["crb"]
    rm_zu = math.sqrt(np.mean(np.square(aa)))
    rm_zaz = math.degrees(rm_zu / (math.cos(math.radians(10)) * math.cos(math.radians(5))))
    print(f"  literal 16384 x 1024 zero-padded 2D FFT: {tz * 1e3:.1f} ms per chirp (1 tag) = "
          f"{tz / best:.0f}x the interpolated pipeline's time for 4 tags ({tz / bare:.0f} x the bare rfft)")
    print(f"  accuracy on the same 20 dB static chirps: zero-padded range RMSE {rm_zr * 1e3:.2f} mm, azimuth "
          f"{rm_zaz:.4f} deg; interpolated {static['range_rmse_m'] * 1e3:.2f} mm, {static['az_rmse_deg']:.4f} deg "
          f"(CRB {b.range_m * 1e3:.2f} mm, {b.azimuth_deg:.4f} deg)")
    result["zeropad_s"] = tz
    return result


def bench_memory(wd: Path, quick: bool) -> None:
    print("\n[6] memory while tracking (peak Python allocation, fixes streamed to CSV)")
    for dur in ((0.5, 1.5) if quick else (1.0, 4.0)):
        path = capture(wd, f"mem{dur:g}", lambda: make_scenario("bench", seed=2, distance_m=5.0, snr_db=25.0), dur)
        with CaptureReader(path) as r:
            n = len(r)
            tracemalloc.start()
            write_track_csv(wd / f"mem{dur:g}.csv", iter_track(r))
            _, peak = tracemalloc.get_traced_memory()
            tracemalloc.stop()
        print(f"  {dur:g} s capture ({n} chirps): peak {peak / 2 ** 20:.1f} MiB")


def bench_leak(wd: Path, n_chirps: int = 120) -> dict:
    """Fraction of detected peaks on which the leakage test fires (it then runs the joint fit).

    The test (``localizer.tone_fit.fit_peaks_reference``) compares the leakage power fitted on a
    peak's outer bins with its noise-only expectation (a Gamma(dof) variable, dof = 3 n_rx) and
    fires above 1 + 4 / sqrt(dof); on noise alone that is its designed false-alarm rate. A peak
    counts as fired when its measured leakage ``leak_*_db`` is finite.
    """
    import dataclasses
    from scipy.stats import gamma
    print(f"\n[7] leakage test: fraction of peaks it fires on ({n_chirps} chirps per scene)")
    base = make_scenario("four-tags", seed=1, duration_s=1.0)
    n_rx = base.profile.n_rx
    dof = 3 * n_rx
    pfa = float(gamma.sf((1.0 + 4.0 / math.sqrt(dof)) * dof, dof))
    print(f"  designed false-alarm rate on noise alone: {pfa:.1e} per peak (dof {dof})")
    scenes = [(f"one clean tag, {s:g} dB", dataclasses.replace(
        make_scenario("four-tags", seed=1, duration_s=1.0, snr_db=float(s)), clutter=(), tags=base.tags[:1]))
        for s in (20, 40, 50, 60)]
    scenes += [("four tags, no clutter (link SNR)", dataclasses.replace(base, clutter=())),
               ("four tags with room clutter (the speed capture)", base)]
    out = {}
    for i, (label, sc) in enumerate(scenes):
        path = wd / f"leak{i}.h5"
        if not path.exists():
            simulate_to_capture(sc, path, seed=1, duration_s=(n_chirps + 4) * sc.profile.chirp_period_s)
        rec = []
        with CaptureReader(path) as r:
            ch = r.read(0, min(len(r), n_chirps))
            loc = Localizer(r.profile, r.plan, PipelineConfig(), calibration=r.calibration, tx_calibration=r.tx_calibration)
            measure = loc._measure

            def recording(*a, _m=measure):
                pk = _m(*a)
                for f, lk in ((pk.f_up_hz, pk.leak_up_db), (pk.f_lo_hz, pk.leak_lo_db)):
                    det = np.isfinite(f)
                    rec.append((int(det.sum()), int(np.sum(det & np.isfinite(lk)))))
                return pk
            loc._measure = recording
            loc.process_block(ch.samples, ch.t_s, ch.tx_index)
        n, fired = (sum(v) for v in zip(*rec))
        out[label] = fired / max(n, 1)
        print(f"  {label}: {n} peaks, the test fires on {100 * fired / max(n, 1):.1f} %")
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--workdir", type=Path, default=Path(tempfile.gettempdir()) / "tagdesign-bench-pipeline")
    ap.add_argument("--quick", action="store_true", help="shorter captures")
    ap.add_argument("--cross-gain", type=float, default=0.3, help="lens tag floor-bounce cross-path gain")
    ap.add_argument("--repeat", type=int, default=5, help="speed: interleaved runs (best and median are printed)")
    ap.add_argument("--only", nargs="*", default=None, help="subset: static drone accel four clutter speed memory ti77 leak")
    a = ap.parse_args()
    a.workdir.mkdir(parents=True, exist_ok=True)
    only = set(a.only or ["static", "drone", "accel", "four", "clutter", "speed", "memory", "ti77", "leak"])
    static = bench_static(a.workdir, a.quick) if ("static" in only or "speed" in only) else None
    if "drone" in only:
        bench_drone(a.workdir, a.quick, a.cross_gain)
    if "accel" in only:
        bench_acceleration(a.workdir, a.quick)
    four = bench_four_tags(a.workdir, a.quick) if ("four" in only or "speed" in only) else None
    if "clutter" in only:
        bench_clutter(a.workdir, a.quick)
    if "speed" in only:
        bench_speed(four, static, max(1, a.repeat))
    if "memory" in only:
        bench_memory(a.workdir, a.quick)
    if "ti77" in only:
        bench_ti77(a.workdir, a.quick)
    if "leak" in only:
        bench_leak(a.workdir)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

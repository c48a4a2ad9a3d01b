"""Simulator speed: sampled chirps per second per scenario, real-time factor, memory while streaming.

Run from the repository root:  python benchmarks/bench_simulate.py [--chirps N] [--full-drone]

Prints, per scenario, the simulated chirps per second (8 Rx x 4096 samples for the paper's radar),
the ratio to the radar's own rate (one sampled chirp every 6.8 ms = 147 chirps/s) and, for a
streamed capture, the peak Python memory (tracemalloc) for two capture lengths — it should not
grow with the length.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from localizer.scenarios import make_scenario  # noqa: E402
from localizer.simulate import simulate_chirps, simulate_to_capture  # noqa: E402


def rate(name: str, n: int, **opts) -> tuple[float, float, float]:
    """(wall-clock chirps/s, CPU chirps/s, CPU rate / the radar's sampled-chirp rate)."""
    sc = make_scenario(name, seed=0, **opts)
    gen = simulate_chirps(sc, 0, n_chirps=n + 2)
    next(gen), next(gen)     # warm-up: static-clutter cache per Tx
    t0, c0 = time.perf_counter(), time.process_time()
    for _ in range(n):
        next(gen)
    dt, dc = time.perf_counter() - t0, time.process_time() - c0
    radar_rate = 1.0 / sc.profile.tx_to_tx_s
    return n / dt, n / dc, n / dc / radar_rate


def memory(name: str, n: int) -> float:
    sc = make_scenario(name, seed=0)
    with tempfile.TemporaryDirectory() as d:
        tracemalloc.start()
        simulate_to_capture(sc, Path(d) / "m.h5", seed=0, n_chirps=n)
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
    return peak / 1e6


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--chirps", type=int, default=60, help="chirps timed per scenario")
    ap.add_argument("--full-drone", action="store_true", help="also time the whole 34 s drone capture to disk")
    a = ap.parse_args()
    print("chirps/s: wall clock (depends on the machine's load) and per CPU second (all threads); "
          "x real time: CPU rate over the radar's sampled-chirp rate")
    print(f"{'scenario':<24s} {'wall ch/s':>9s} {'CPU ch/s':>9s} {'x real time':>12s}")
    for name, opts in [("bench", {}), ("static", {}), ("drone-ideal", {}), ("drone", {}), ("drone-vibration", {}),
                       ("four-tags", {}), ("drive-by", {}), ("constant-acceleration", {}),
                       ("baseline-walk", {})]:
        r, c, x = rate(name, a.chirps, **opts)
        print(f"{name:<24s} {r:9.1f} {c:9.1f} {x:12.2f}")
    m1, m2 = memory("drone", 64), memory("drone", 512)
    print(f"peak traced memory streaming the drone scenario to disk: {m1:.1f} MB for 64 chirps, "
          f"{m2:.1f} MB for 512 chirps")
    if a.full_drone:
        sc = make_scenario("drone", seed=0)
        with tempfile.TemporaryDirectory() as d:
            t0, c0 = time.perf_counter(), time.process_time()
            simulate_to_capture(sc, Path(d) / "drone.h5", seed=0)
            dt, dc = time.perf_counter() - t0, time.process_time() - c0
            size = (Path(d) / "drone.h5").stat().st_size / 1e6
        print(f"full drone capture ({sc.duration_s:g} s of flight): {dt:.1f} s wall clock, {dc:.1f} s CPU, {size:.0f} MB")


if __name__ == "__main__":
    main()

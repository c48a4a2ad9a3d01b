"""``tagdesign emulate [--pty | --port PORT] --scenario NAME``: a radar emulator on a serial link.

Simulates the scenario into a capture file (the simulator is slower than real time), then streams
its chirps in the wire protocol (docs/serial-protocol.md) at the profile's real rate to a fresh
pseudo-terminal or to a port, optionally injecting faults. ``tagdesign track --port PTY --like
CAPTURE`` tracks the stream; ``tagdesign track CAPTURE`` gives the offline result on the same chirps.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import tempfile
import threading
from pathlib import Path

from ._args import BAUDRATE, POSITIVE_S, SEED, add_force, check_new_file, number
from ._outputs import Outputs

ORDER = 62

FRAME_FRACTION = number(ge=0.0, le=1.0, unit="a fraction of frames")
FRAMES = number(ge=0, le=10**12, integer=True, unit="frames")
SPEED = number(ge=0.0, le=1.0e6, unit="time scale: 1 = real time, 0 = as fast as possible")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("emulate", help="stream simulated radar chirps over a pty or serial port (radar emulator)",
                       description="A radar emulator: simulate a scenario (or take a capture), then stream its chirps "
                       "in the serial protocol of docs/serial-protocol.md at the radar's real rate to a new "
                       "pseudo-terminal (--pty, the default; its path is printed) or to PORT. Faults can be injected "
                       "for testing a reader. Ends when the chirps run out, on --disconnect-after, when the reader "
                       "closes the pty (also when it was killed), or on Ctrl-C / SIGTERM (the ledger line still prints; exit "
                       "130 / 143).")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--pty", action="store_true", help="stream to a new pseudo-terminal (default)")
    where.add_argument("--port", metavar="PORT", help="stream to this serial device or pyserial URL instead")
    src = p.add_mutually_exclusive_group(required=True)
    from localizer.emulator import MAX_FAULT_BYTES
    from localizer.scenarios import SCENARIOS

    fault_bytes = number(ge=1, le=MAX_FAULT_BYTES, integer=True, unit="bytes")

    src.add_argument("--scenario", metavar="NAME", help=f"scenario to simulate: {', '.join(SCENARIOS)}")
    src.add_argument("--capture", type=Path, metavar="FILE.h5", help="replay this int16 capture file instead")
    p.add_argument("--seed", type=SEED, default=0, help="simulation seed (default 0)")
    p.add_argument("--duration", type=POSITIVE_S, metavar="S", help="seconds of radar time (default: the scenario's)")
    p.add_argument("--sim-out", type=Path, metavar="FILE.h5",
                   help="where the simulated capture goes (default: a new temporary directory; kept)")
    p.add_argument("--speed", type=SPEED, default=1.0,
                   help="time scale: 1 = the radar's real rate (default), 2 = twice as fast, 0 = as fast as possible")
    p.add_argument("--corrupt", type=FRAME_FRACTION, default=0.0, metavar="RATE",
                   help="fraction of frames with one byte flipped")
    p.add_argument("--drop", type=FRAME_FRACTION, default=0.0, metavar="RATE",
                   help="fraction of frames losing a run of bytes")
    p.add_argument("--drop-max-bytes", type=fault_bytes, default=64, metavar="N", help="longest dropped run (default 64)")
    p.add_argument("--garbage", type=FRAME_FRACTION, default=0.0, metavar="RATE",
                   help="fraction of frames preceded by a burst of random bytes")
    p.add_argument("--garbage-max-bytes", type=fault_bytes, default=256, metavar="N", help="longest burst (default 256)")
    p.add_argument("--disconnect-after", type=FRAMES, metavar="N", help="hang up after N frames, mid-frame")
    p.add_argument("--fault-seed", type=SEED, default=0, help="seed of the fault generator (default 0)")
    p.add_argument("--ledger", type=Path, metavar="FILE.json",
                   help="write what was sent and injected, and the counts a correct reader must report")
    p.add_argument("--reader-timeout", type=POSITIVE_S, metavar="S", help="give up if no reader connects within S seconds")
    p.add_argument("--baudrate", type=BAUDRATE, default=3_000_000, help="line rate for --port on a real UART (bit/s)")
    add_force(p, "the --sim-out capture and the --ledger file")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    from ..live_dca1000 import add_emulate_arguments

    add_emulate_arguments(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if getattr(args, "dca1000", False):
        from ..live_dca1000 import run_emulate

        return run_emulate(args)
    from localizer.capture import CaptureReader
    from localizer.emulator import FaultPlan, PortLink, PtyLink, capture_chirps, emulate
    from localizer.errors import LocalizerError
    from localizer.link_capacity import data_rates

    from ..progress import stderr_progress

    faults = FaultPlan(corrupt_rate=args.corrupt, drop_rate=args.drop, drop_max_bytes=args.drop_max_bytes,
                       garbage_rate=args.garbage, garbage_max_bytes=args.garbage_max_bytes,
                       disconnect_after=args.disconnect_after, seed=args.fault_seed)
    force = getattr(args, "force", False)
    if args.ledger is not None:   # refused before the slow simulation, written at the end
        check_new_file(args.ledger, "--ledger", force)
    if args.capture is not None:
        cap = args.capture
    else:
        from localizer.scenarios import make_scenario
        from localizer.simulate import simulate_to_capture

        sc = make_scenario(args.scenario, seed=args.seed, duration_s=args.duration)
        faults.check_frame_bytes(_frame_bytes(sc.profile), "--drop-max-bytes")  # before the slow simulation
        cap = args.sim_out or Path(tempfile.mkdtemp(prefix="tagdesign-emulate-")) / f"{args.scenario}-seed{args.seed}.h5"
        print(f"simulating {args.scenario!r} (seed {args.seed}, {args.duration or sc.duration_s:g} s) into {cap}",
              file=sys.stderr, flush=True)
        with Outputs(force=force) as outs:   # --sim-out appears only once complete; never over a file without --force
            simulate_to_capture(sc, outs.file(cap, "--sim-out"), seed=args.seed, duration_s=args.duration,
                                progress=(lambda *a: None) if args.quiet else stderr_progress())
    with CaptureReader(cap) as r:
        prof, n = r.profile, r.n_chirps
    faults.check_frame_bytes(_frame_bytes(prof), "--drop-max-bytes")
    rates = data_rates(prof)
    link = PtyLink() if args.port is None else PortLink(args.port, baudrate=args.baudrate)
    print(f"pty: {link.path}" if args.port is None else f"port: {link.path}", flush=True)
    print(f"track it with: tagdesign track --port {link.path} --like {cap} [--record FILE.h5]", flush=True)
    stop = threading.Event()
    interrupted = []

    def on_signal(signum, frame):  # noqa: ANN001 - ends the stream between frames, the ledger still prints
        interrupted.append(signum)
        stop.set()

    old = {sig: signal.signal(sig, on_signal) for sig in (signal.SIGTERM, signal.SIGINT)}
    try:
        if args.port is None:
            print("waiting for a reader ...", file=sys.stderr, flush=True)
            if not link.wait_for_reader(args.reader_timeout, should_stop=stop.is_set):
                if interrupted:
                    print("interrupted before a reader connected", file=sys.stderr)
                    return 128 + int(interrupted[0])
                raise LocalizerError(f"no reader opened {link.path} within --reader-timeout {args.reader_timeout} s")
        pace = (f"{rates['chirps_per_s'] * args.speed:.1f} chirps/s, {rates['schedule_mb_s'] * args.speed:.2f} MB/s"
                if args.speed > 0 else "as fast as the link takes them")
        print(f"streaming {n} chirps of {prof.name!r} ({pace})", file=sys.stderr, flush=True)
        led = emulate(capture_chirps(cap), link, chirp_duration_s=prof.chirp_duration_s, speed=args.speed,
                      faults=faults, should_stop=stop.is_set)
        if led.end_reason not in ("reader closed", "interrupted"):
            link.drain()
    finally:
        link.close()
        for sig, h in old.items():
            signal.signal(sig, h)
    print(led.line(), flush=True)
    if args.ledger is not None:
        with Outputs(force=force) as outs:
            outs.file(args.ledger, "--ledger").write_text(json.dumps(led.to_dict(), indent=2))
        print(f"wrote {args.ledger}")
    if interrupted:
        print("interrupted", file=sys.stderr)
        return 128 + int(interrupted[0])  # 130 for Ctrl-C, 143 for SIGTERM
    return 0


def _frame_bytes(profile) -> int:  # noqa: ANN001
    """Wire frame size of one chirp of ``profile`` (bytes)."""
    from localizer.protocol import HEADER_LEN, TRAILER_LEN

    return HEADER_LEN + profile.n_rx * profile.n_samples * (2 if profile.complex_sampling else 1) * 2 + TRAILER_LEN

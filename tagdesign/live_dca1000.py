"""``tagdesign track --dca1000`` and ``tagdesign emulate --dca1000``: a TI DCA1000's UDP raw-data stream.

``track --dca1000 --config RADAR.(mmwave.json|setup.json|cfg) [--board B] --record cap.h5``
binds the host data port (``--dca1000-bind 192.168.33.30:4098``, the card's default), reassembles
complete chirps (:mod:`localizer.dca1000_udp`), records them like the serial path (flushed every
0.5 s; the recording equals ``tagdesign import`` of the same data minus lost chirps), tracks the
tags with the DragonFly pipeline as chirps arrive, and prints the link counters (packets, lost
packets, reordered, lost chirps). ``emulate --dca1000 --capture cap.h5 --dca1000-to
127.0.0.1:4098`` sends an int16 capture as that stream to a loopback address, with
``--loss`` / ``--reorder`` injection.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path
from typing import Any

from localizer.errors import LocalizerError


def _addr(s: str, what: str) -> tuple[str, int]:
    host, sep, port = str(s).rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 <= int(port) < 65536:
        raise LocalizerError(f"{what} = {s!r}; expected HOST:PORT, e.g. 127.0.0.1:4098")
    return host, int(port)


def add_track_arguments(p: argparse.ArgumentParser) -> None:
    """Options of ``track --dca1000``."""
    g = p.add_argument_group("live from a TI DCA1000 (UDP raw data, docs/radars.md)")
    g.add_argument("--dca1000", action="store_true", help="track the DCA1000's UDP stream (needs --config)")
    g.add_argument("--config", type=Path, help="with --dca1000: the radar's *.mmwave.json, *.setup.json or SDK .cfg")
    g.add_argument("--dca-config", type=Path, help="with --dca1000: DCA1000 CLI cf.json to check against --config")
    g.add_argument("--board", help="with --dca1000: iwr1642boost, awr1843boost or iwr6843isk")
    g.add_argument("--dca1000-bind", default="192.168.33.30:4098", metavar="HOST:PORT",
                   help="with --dca1000: local address the card sends to (default 192.168.33.30:4098)")
    from .commands._args import number

    g.add_argument("--dca1000-idle-s", type=number(gt=0.0, le=3600.0, unit="s"), default=2.0, metavar="S",
                   help="with --dca1000: end after S seconds without a packet (default 2)")


def run_track(args: argparse.Namespace, tags: Any, cfg: Any) -> int:
    """``track --dca1000``."""
    import numpy as np

    from localizer.dca1000_udp import DCA1000Receiver, record_stream
    from localizer.importers import read_ti_config
    from localizer.importers.dca1000 import _board_for
    from localizer.importers.ti_config import profile_from_config
    from localizer.pipeline import write_track_csv

    from .live import _as_plan, _fmt_fix, localizer_for

    if args.config is None:
        raise LocalizerError("track --dca1000: give --config (the radar configuration the stream was recorded with)")
    rc = read_ti_config(args.config, args.dca_config)
    board = _board_for(rc, args.board)
    prof = profile_from_config(rc, board)
    plan = _as_plan(tags)
    rec = args.record
    if rec is None:
        rec = Path(tempfile.mkdtemp(prefix="tagdesign-dca1000-")) / "live.h5"
    if Path(rec).exists():
        if not getattr(args, "force", False):
            raise LocalizerError(f"--record {rec}: exists; pass --force to replace it (never overwritten without)")
        Path(rec).unlink()   # --force, inputs checked; `track` verified it is a regular file (the stream records in place)
    loc = localizer_for(prof, plan["tags"]) if plan else None
    if loc is None:
        print("no --plan/--tags: recording only, no tracking", file=sys.stderr)
    fixes = []
    scale = np.float32(1.0 / 2 ** (rc.adc_bits - 1))

    def on_chirps(codes, t, tx) -> None:
        if loc is None:
            return
        x = codes.astype(np.float32) * scale
        if prof.complex_sampling:
            x = x[..., 0] + 1j * x[..., 1]
        for f in loc.process_chirp(x[0], float(t[0]), int(tx[0])):
            fixes.append(f)
            if not args.quiet_fixes:
                print(_fmt_fix(f), flush=True)

    host, port = _addr(args.dca1000_bind, "--dca1000-bind")
    with DCA1000Receiver(rc.bytes_per_chirp, host=host, port=port, idle_timeout_s=args.dca1000_idle_s) as rx:
        print(f"listening on UDP {host}:{rx.address[1]} for {prof.name} ({rc.n_rx} Rx x {rc.n_samples} "
              f"{rc.adc_format} samples, {rc.bytes_per_chirp} bytes per chirp)", flush=True)
        st = record_stream(rx, rc, board, rec, plan=plan, on_chirps=on_chirps)
    if loc is not None:
        fixes.extend(loc.flush())
    s = st.as_dict()
    print(f"ended: {s['chirps']} chirps delivered, {s['lost_chirps']} lost chirps, {s['packets']} packets, "
          f"{s['lost_packets']} lost packets, {s['reordered']} reordered, {s['duplicates']} duplicates, "
          f"{s['malformed']} malformed; recorded to {rec}")
    if args.out is not None:
        write_track_csv(args.out, fixes)
        print(f"wrote {args.out}: {len(fixes)} fixes")
    return 0


def add_emulate_arguments(p: argparse.ArgumentParser) -> None:
    """Options of ``emulate --dca1000``."""
    g = p.add_argument_group("DCA1000 UDP emulator (loopback only)")
    g.add_argument("--dca1000", action="store_true", help="send --capture as a DCA1000 raw-mode UDP stream")
    g.add_argument("--dca1000-to", default="127.0.0.1:4098", metavar="HOST:PORT",
                   help="loopback destination (default 127.0.0.1:4098)")
    from .commands._args import number

    packet_fraction = number(ge=0.0, lt=1.0, unit="a fraction of packets")
    g.add_argument("--loss", type=packet_fraction, default=0.0, help="with --dca1000: fraction of packets dropped")
    g.add_argument("--reorder", type=packet_fraction, default=0.0, help="with --dca1000: fraction of packets swapped")
    g.add_argument("--packet-bytes", type=number(ge=2, le=65496, integer=True, unit="bytes, even"), default=1456,
                   help="with --dca1000: ADC bytes per packet (1456)")
    g.add_argument("--rate-mbps", type=number(gt=0.0, le=1.0e5, unit="Mbit/s"), default=200.0,
                   help="with --dca1000: send rate, Mbit/s (200)")


def run_emulate(args: argparse.Namespace) -> int:
    """``emulate --dca1000``: an int16 capture (e.g. from ``tagdesign import``) -> UDP datagrams."""
    import numpy as np

    from localizer.capture import CaptureReader
    from localizer.dca1000_udp import inject, packetize, send_stream
    from localizer.importers import encode_words

    if getattr(args, "capture", None) is None:
        raise LocalizerError("emulate --dca1000: give --capture FILE.h5 (an int16 capture, e.g. from tagdesign import)")
    host, port = _addr(args.dca1000_to, "--dca1000-to")
    with CaptureReader(args.capture) as r:
        if r.sample_format != "int16":
            raise LocalizerError(f"--capture {args.capture}: {r.sample_format} samples; the DCA1000 stream carries "
                                 "int16 ADC codes")
        codes = np.asarray(r._samples[: r.n_chirps])
        layout = r.meta.get("layout", "2lane")
    stream = encode_words(codes, layout).astype("<i2").tobytes()
    pk, dropped = inject(packetize(stream, args.packet_bytes), args.loss, args.reorder, seed=args.seed)
    n = send_stream(pk, host, port, args.rate_mbps * 1e6 / 8)
    print(f"sent {len(pk)} packets ({n} bytes) of {codes.shape[0]} chirps to {host}:{port}; dropped "
          f"{len(dropped)} packets on purpose")
    return 0

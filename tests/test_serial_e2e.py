"""End to end through a real pty: a simulated flight streamed by the emulator and tracked live
matches the offline result on the same chirps; the recording tracks to the same fixes; the
emulate command's fault ledger matches what a reader counts."""

from __future__ import annotations

import collections
import contextlib
import io
import json
import re
import threading

import numpy as np
import pytest

from localizer.capture import CaptureReader
from localizer.emulator import EmulatorThread, FaultPlan, capture_chirps
from localizer.live import LiveSession
from localizer.pipeline import track_capture
from localizer.scenarios import make_scenario
from localizer.serial_port import SerialChirpReader
from localizer.simulate import simulate_to_capture
from tagdesign.cli import main
from tagdesign.live import localizer_for

from conftest import restored_cli_state


@pytest.fixture(scope="module")
def flight(tmp_path_factory):
    """0.6 s of the drone flight (the paper's radar profile, no impairments): capture + offline fixes."""
    path = tmp_path_factory.mktemp("e2e") / "flight.h5"
    simulate_to_capture(make_scenario("drone-ideal", seed=3, duration_s=0.6), path, seed=3, duration_s=0.6)
    with CaptureReader(path) as r:
        fixes = track_capture(r)
    return path, fixes


def _live(cap, faults=FaultPlan(), record=None, speed=1.0):
    with CaptureReader(cap) as r:
        prof, plan, cal, tcal, vpl = r.profile, r.plan, r.calibration, r.tx_calibration, r.volts_per_lsb
    emu = EmulatorThread(capture_chirps(cap), chirp_duration_s=prof.chirp_duration_s, speed=speed, faults=faults)
    loc = localizer_for(prof, plan, cal, tcal)
    reader = SerialChirpReader.for_profile(emu.path, prof, idle_timeout_s=30)
    sess = LiveSession(reader, prof, vpl, process_block=loc.process_block, finish=loc.flush, record=record, plan=plan,
                       calibration=cal, tx_calibration=tcal)
    fixes = [f for fs in sess.iter_fixes() for f in fs]
    return fixes, sess.summary, emu.join()


def _xyz(fixes):
    return np.array([[f.x_m, f.y_m, f.z_m] for f in fixes])


def test_live_flight_matches_offline_and_its_recording(flight, tmp_path):
    cap, offline = flight
    assert len(offline) > 50  # the pipeline does fix this flight
    rec = tmp_path / "rec.h5"
    live, s, led = _live(cap, record=rec)
    assert s.stats.errors == 0 and s.stats.gaps == 0 and s.chirps == led.frames and s.processor_errors == 0
    assert [(f.tag, f.chirp_index, f.tx_index) for f in live] == [(f.tag, f.chirp_index, f.tx_index) for f in offline]
    # the wire carries integer nanoseconds, so times differ by < 0.5 ns and positions by far less than a µm
    assert np.allclose([f.t_s for f in live], [f.t_s for f in offline], rtol=0, atol=1e-9)
    assert np.abs(_xyz(live) - _xyz(offline)).max() < 1e-6
    with CaptureReader(rec) as r:
        assert r.n_chirps == s.chirps and r.plan == CaptureReader(cap).plan
        again = track_capture(r)
    assert [(f.tag, f.chirp_index) for f in again] == [(f.tag, f.chirp_index) for f in live]
    assert np.abs(_xyz(again) - _xyz(live)).max() < 1e-9
    assert s.stats.max_lag_s < 2.0  # kept up, even on a shared machine (the benchmark prints the real lag)


def test_live_flight_with_faults_passes_only_intact_chirps(flight, tmp_path):
    cap, _ = flight
    rec = tmp_path / "faulty.h5"
    faults = FaultPlan(corrupt_rate=0.1, drop_rate=0.05, garbage_rate=0.1, seed=9)
    live, s, led = _live(cap, faults=faults, record=rec, speed=0)
    exp = led.expected_counts()
    assert len(led.damaged) >= 5
    for key, value in exp.items():
        assert getattr(s.stats, key) == value, key
    with CaptureReader(cap) as src, CaptureReader(rec) as r:
        got, ref = r.read(), src.read()
        assert r.n_chirps == len(led.intact_sequences)
        assert np.array_equal(got.samples, ref.samples[led.intact_sequences])  # every chirp recorded is intact
        again = track_capture(r)
    assert np.abs(_xyz(again) - _xyz(live)).max() < 1e-9 and len(again) == len(live)


class _PerThread(io.TextIOBase):
    """sys.stdout/sys.stderr while commands run in-process in two threads: the text of each thread
    kept apart; ``ready`` is set when a ``pty: PATH`` line (printed by ``emulate --pty``) arrives."""

    def __init__(self):
        self._parts, self._lock = collections.defaultdict(list), threading.Lock()
        self.pty, self.ready = None, threading.Event()

    def writable(self):
        return True

    def write(self, s):
        with self._lock:
            self._parts[threading.get_ident()].append(s)
        m = re.match(r"pty: (/dev/\S+)", s)
        if m and self.pty is None:
            self.pty = m.group(1)
            self.ready.set()
        return len(s)

    def text(self, ident=None):
        return "".join(self._parts[threading.get_ident() if ident is None else ident])


def _emulate_with(peer, *argv):
    """``tagdesign emulate ARGV`` in-process (main thread: it installs a SIGTERM handler) while
    ``peer(pty_path)`` runs in a thread once the pty is printed: (status, stdout, stderr, peer thread id, outs)."""
    out, err, box = _PerThread(), _PerThread(), {}

    def run_peer():
        try:
            if not out.ready.wait(60):
                raise AssertionError("emulate printed no 'pty: PATH' line")
            box["result"] = peer(out.pty)
        except BaseException as exc:  # noqa: BLE001 - re-raised in the test's thread
            box["error"] = exc

    t = threading.Thread(target=run_peer, daemon=True)
    with restored_cli_state(), contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        t.start()
        rc = main(["emulate", *map(str, argv)])
        t.join(120)
    assert not t.is_alive(), "the peer of emulate did not finish"
    if "error" in box:
        raise box["error"]
    return rc, out.text(), err.text(), t.ident, (out, err), box.get("result")


def test_emulate_command_ledger_matches_the_reader(tmp_path):
    cap = tmp_path / "st.h5"
    ledger = tmp_path / "ledger.json"

    def read(pty):
        with CaptureReader(cap) as r:
            prof = r.profile
        with SerialChirpReader.for_profile(pty, prof, idle_timeout_s=30) as rd:
            return list(rd.chirps()), rd.stats

    rc, out, err, _, (o, _), (got, st) = _emulate_with(
        read, "--pty", "--scenario", "static", "--duration", "0.15", "--sim-out", cap, "--speed", "0", "--corrupt",
        "0.2", "--garbage", "0.3", "--drop", "0.1", "--fault-seed", "3", "--ledger", ledger, "--reader-timeout", "60",
        "--quiet")
    assert rc == 0, err
    first, hint = out.splitlines()[:2]
    assert first == f"pty: {o.pty}", out
    assert hint.startswith(f"track it with: tagdesign track --port {o.pty} --like {cap}"), hint
    assert "sent " in out
    exp = json.loads(ledger.read_text())["expected_reader_counts"]
    for key, value in exp.items():
        assert getattr(st, key) == value, key
    assert len(got) == exp["frames_ok"] > 0


def _main(capsys, *argv):
    """Run the command line in-process (fast): (exit status, stdout, stderr)."""
    from tagdesign.cli import main

    rc = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return rc, out, err


def test_emulate_command_bad_input(capsys, tmp_path):
    rc, out, err = _main(capsys, "emulate", "--pty", "--scenario", "no-such-scenario")
    assert rc == 2 and "no-such-scenario" in err and "allowed" in err
    rc, out, err = _main(capsys, "emulate", "--pty", "--capture", tmp_path / "missing.h5")
    assert rc == 2 and "missing.h5" in err
    rc, out, err = _main(capsys, "emulate", "--pty", "--scenario", "static", "--corrupt", "2")
    assert rc == 2 and "argument --corrupt: 2 is not allowed; allowed: a finite number >= 0 and <= 1" in err
    rc, out, err = _main(capsys, "emulate", "--pty", "--scenario", "static", "--drop", "0.1", "--drop-max-bytes",
                         "100000")  # longer than a frame (65 572 B): was a crash mid-stream
    assert rc == 2 and "--drop-max-bytes = 100000; allowed: 1 .. 65571" in err and "simulating" not in err


def test_cli_emulate_and_track_port_record_then_track_the_recording(flight, tmp_path, cli):
    """The issue's workflow: `emulate --pty` | `track --port PTY --record cap.h5`, then `track cap.h5`."""
    cap, offline = flight
    rec, live_csv, off_csv = tmp_path / "cap.h5", tmp_path / "live.csv", tmp_path / "off.csv"

    def track(pty):  # `tagdesign track --port PTY ...`, in-process in its own thread
        return main(["track", "--port", pty, "--like", str(cap), "--record", str(rec), "--out", str(live_csv),
                     "--status-interval", "0.2"])

    emu_rc, _, emu_err, ident, (o, e), trk_rc = _emulate_with(track, "--pty", "--capture", cap, "--quiet")
    trk_out, trk_err = o.text(ident), e.text(ident)
    assert trk_rc == 0, trk_err
    assert emu_rc == 0, emu_err
    fix_lines = [ln for ln in trk_out.splitlines() if ln.startswith("t ")]
    assert len(fix_lines) == len(offline) and " tag " in fix_lines[0] and " SNR " in fix_lines[0]
    assert "link: " in trk_err and "frames/s" in trk_err and "lag " in trk_err
    assert "ended (disconnected)" in trk_out and f"recorded {len(CaptureReader(cap))} chirps" in trk_out
    rc, out, err = cli("track", str(rec), "--out", str(off_csv))
    assert rc == 0, err
    assert live_csv.read_text() == off_csv.read_text()  # live and offline: the same fixes, to the last digit


def test_cli_track_port_bad_input(capsys, tmp_path):
    rc, out, err = _main(capsys, "track", "--port", "/dev/no-such-radar", "--tags", "a=250kHz")
    assert rc == 2 and "/dev/no-such-radar" in err and "allowed" in err
    rc, out, err = _main(capsys, "track", "--port", "/dev/no-such-radar")
    assert rc == 2 and "tag plan" in err
    rc, out, err = _main(capsys, "track", tmp_path / "a.h5", "--port", "/dev/no-such-radar")
    assert rc == 2 and "not both" in err
    rc, out, err = _main(capsys, "track", "--port", "/dev/no-such-radar", "--like", tmp_path / "missing.h5")
    assert rc == 2 and "missing.h5" in err
    rc, out, err = _main(capsys, "track")
    assert rc == 2 and "--out" in err
    existing = tmp_path / "keep.h5"
    existing.write_bytes(b"precious")
    from localizer.emulator import EmulatorThread

    emu = EmulatorThread([], reader_timeout_s=2)
    rc, out, err = _main(capsys, "track", "--port", emu.path, "--tags", "a=250kHz", "--record", existing)
    assert rc == 2 and "exists" in err and existing.read_bytes() == b"precious"

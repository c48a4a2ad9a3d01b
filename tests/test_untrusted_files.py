"""Untrusted input files (issue 15, part A): every hostile capture or Touchstone file is one clear error.

Each bad file gives exit 2 (or a LocalizerError / ArrayError) with one line naming the file and
the field, never a traceback, never code execution, never a read outside the file, never a hang.
The hostile files come from tests/fault_inputs.py (shared with benchmarks/fault_matrix.py).
"""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import fault_inputs as F
from conftest import subprocess_env, tagdesign_command
from localizer.capture import CaptureReader
from localizer.errors import LocalizerError
from pixel_array.errors import ArrayError
from pixel_array.switch import read_touchstone

SETTINGS = settings(derandomize=True, deadline=2000, max_examples=30, database=None,
                    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])


def _one_error_line(se: str) -> str:
    lines = [ln for ln in se.splitlines() if ln.startswith("error:")]
    assert len(lines) == 1 and "Traceback" not in se, se
    return lines[0]


@pytest.fixture(scope="module")
def bases(tmp_path_factory):
    d = tmp_path_factory.mktemp("bases")
    return {"int16": F.small_capture(d / "base.h5"), "float32": F.small_capture(d / "fbase.h5", sample_format="float32")}


# --- Touchstone ---------------------------------------------------------------------------------
def test_pickled_s2p_never_runs_through_link_check_and_verify(cli, tmp_path):
    from tagdesign.design import default_design_text

    marker = tmp_path / "PWNED"
    for name in ("switch_on.s2p", "switch_off.s2p"):
        (tmp_path / name).write_bytes(F.pickle_payload(marker))
    design = tmp_path / "tag.toml"
    design.write_text(default_design_text().replace('# s2p_on = "my_on.s2p"', 's2p_on = "switch_on.s2p"')
                      .replace('# s2p_off = "my_off.s2p"', 's2p_off = "switch_off.s2p"'))
    for args in (("link", design), ("check", design),
                 ("verify", design, "--capture", tmp_path / "switch_on.s2p", "--distance-m", "3", "--switch-on",
                  tmp_path / "switch_on.s2p", "--switch-off", tmp_path / "switch_off.s2p", "--out", tmp_path / "r",
                  "--quiet")):
        rc, so, se = cli(*args)
        assert rc == 2, se
        line = _one_error_line(se)
        assert "switch_on.s2p" in line and "switch ON state" in line
        assert not marker.exists(), f"{args[0]}: unpickling ran code"
    # a text (protocol 0) pickle has no NUL byte: it reaches the Touchstone parser, which never unpickles
    p0 = tmp_path / "p0.s2p"
    p0.write_bytes(F.pickle_payload(marker, protocol=0))
    with pytest.raises(ArrayError, match="Touchstone"):
        read_touchstone(p0, "switch ON state")
    assert not marker.exists()


@pytest.mark.parametrize("case", sorted(F.S2P_CASES))
def test_touchstone_cases(tmp_path, case):
    make, needle = F.S2P_CASES[case]
    marker = tmp_path / "PWNED"
    p = make(tmp_path, marker)
    if needle is None:
        net = read_touchstone(p, "--s11")
        assert net.nports == 2 and len(net.f) == 9 and abs(net.s[0, 1, 1] + 0.9) < 1e-9
        return
    with pytest.raises(ArrayError) as ei:
        read_touchstone(p, "--s11")
    msg = str(ei.value)
    assert needle in msg and str(p) in msg and "\n" not in msg and "allowed" in msg, msg
    assert not marker.exists()


def test_verify_s11_fifo_and_directory_exit_2_without_blocking(cli, tmp_path, bases):
    from tagdesign.design import default_design_path

    fifo, _ = F.S2P_CASES["fifo"]
    for p, word in ((fifo(tmp_path, tmp_path / "m"), "FIFO"), (tmp_path, "directory")):
        rc, so, se = cli("verify", default_design_path(), "--capture", bases["int16"], "--distance-m", "3",
                         "--s11", p, "--out", tmp_path / "r", "--quiet")
        assert rc == 2 and word in _one_error_line(se) and "not found" not in se, se


@SETTINGS
@given(line=st.integers(0, 10), col=st.integers(0, 60), text=st.text(alphabet="0123456789.eE+-naif# !\t", max_size=6))
def test_mutated_touchstone_text_is_parsed_or_refused(tmp_path_factory, line, col, text):
    lines = F.s2p_text().splitlines()
    i = line % len(lines)
    lines[i] = lines[i][:col] + text + lines[i][col + len(text):]
    p = tmp_path_factory.mktemp("s2p") / "m.s2p"
    p.write_text("\n".join(lines) + "\n")
    try:
        net = read_touchstone(p, "--s11")
    except ArrayError as exc:
        assert str(p) in str(exc) and "\n" not in str(exc)
        return
    assert np.all(np.isfinite(net.s)) and np.all(np.diff(net.f) > 0)


# --- captures -----------------------------------------------------------------------------------
@pytest.mark.parametrize("name", sorted(F.CAPTURE_MUTATIONS) + sorted(F.FLOAT_MUTATIONS))
def test_hostile_capture_exits_2_naming_the_field(cli, tmp_path, bases, name):
    base = bases["float32" if name in F.FLOAT_MUTATIONS else "int16"]
    p, needle = F.mutated_capture(base, tmp_path / f"{name}.h5", name)
    out = tmp_path / "t.csv"
    rc, so, se = cli("track", p, "--out", out)
    assert rc == 2, so + se
    line = _one_error_line(se)
    assert str(p) in line and needle in line, line
    assert not out.exists() and not list(tmp_path.glob(".t.csv*")), "a failing track left a CSV behind"


def test_failing_track_leaves_an_existing_csv_untouched(cli, tmp_path, bases):
    p, _ = F.mutated_capture(bases["float32"], tmp_path / "nan.h5", "float_samples_1pct_nan")
    out = tmp_path / "t.csv"
    out.write_text("mine\n")
    rc, so, se = cli("track", p, "--out", out)
    assert rc == 2 and "--force" in se and out.read_text() == "mine\n"   # refused before the capture is read
    rc, so, se = cli("track", p, "--out", out, "--force")
    assert rc == 2 and "246 non-finite" in se and out.read_text() == "mine\n"
    assert sorted(x.name for x in tmp_path.iterdir()) == ["nan.h5", "t.csv"]


def test_capture_path_that_is_not_a_regular_file(cli, tmp_path):
    fifo = tmp_path / "cap.h5"
    os.mkfifo(fifo)
    sig = tmp_path / "sig.h5"
    sig.write_bytes(F.HDF5_SIGNATURE)
    for p, word in ((fifo, "FIFO"), (tmp_path, "directory"), (sig, "superblock")):
        rc, so, se = cli("track", p, "--out", tmp_path / "t.csv")
        assert rc == 2 and word in _one_error_line(se), se


@SETTINGS
@given(frac=st.floats(0.0, 0.9999))
def test_truncated_capture_is_refused_at_any_offset(tmp_path_factory, bases, frac):
    base = bases["int16"]
    n = int(frac * os.path.getsize(base))
    p = F.truncated_copy(base, tmp_path_factory.mktemp("cut") / "cut.h5", n)
    with pytest.raises(LocalizerError) as ei:
        CaptureReader(p)
    msg = str(ei.value)
    assert str(p) in msg and "\n" not in msg
    assert any(w in msg for w in ("truncated", "not an HDF5 file", "superblock")), msg


@SETTINGS
@given(offsets=st.lists(st.integers(0, 2**31), min_size=1, max_size=4), value=st.integers(0, 255))
def test_corrupted_capture_bytes_are_read_or_refused(tmp_path_factory, bases, offsets, value):
    p = F.flip_bytes(bases["int16"], tmp_path_factory.mktemp("flip") / "f.h5", offsets, [value] * len(offsets))
    try:
        with CaptureReader(p) as r:
            c = r.read()
    except LocalizerError as exc:
        assert str(p) in str(exc) and "\n" not in str(exc)
        return
    assert c.samples.shape[0] == r.n_chirps and np.all(np.diff(c.t_s) > 0)


def test_truncated_capture_of_a_crashed_writer_does_not_hang_track(tmp_path):
    """The case that hung in HDF5's SWMR retry loop: a killed SWMR writer's file, then cut short."""
    code = ("import os, sys\nimport numpy as np\nfrom firmware_config.radar import get_profile\n"
            "from localizer.capture import CaptureWriter\np = get_profile('tinyrad-24ghz')\n"
            "w = CaptureWriter(sys.argv[1], p, sample_format='int16', volts_per_lsb=1e-3, chirps_per_chunk=8)\n"
            "w.append(np.ones((64, p.n_rx, p.n_samples), np.int16), np.arange(64.0), np.zeros(64, int))\n"
            "w.flush()\nos._exit(9)\n")
    full = tmp_path / "full.h5"
    proc = subprocess.run([sys.executable, "-P", "-c", code, str(full)], env=subprocess_env(), timeout=60)
    assert proc.returncode == 9
    cut = F.truncated_copy(full, tmp_path / "cut.h5", os.path.getsize(full) // 3)
    proc = subprocess.run(tagdesign_command("track", cut, "--out", tmp_path / "t.csv"), env=subprocess_env(),
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2, proc.stderr
    assert "truncated" in _one_error_line(proc.stderr) and not (tmp_path / "t.csv").exists()


# --- importers ----------------------------------------------------------------------------------
def test_importer_inputs_are_bounded_and_never_unpickled(tmp_path):
    import zipfile

    import h5py

    from localizer.importers.arrays import MAX_ARRAY_BYTES, load_numpy
    from localizer.importers.ti_config import read_ti_config
    from localizer.importers.tinyrad import read_tinyrad_mat

    marker = tmp_path / "PWNED"
    pk = tmp_path / "a.npy"
    pk.write_bytes(b"\x93NUMPY\x01\x00v\x00{'descr': '|O', 'fortran_order': False, 'shape': (1,), }" + b" " * 50 + b"\n"
                   + F.pickle_payload(marker))
    with pytest.raises(LocalizerError):
        load_numpy(pk)
    assert not marker.exists()
    bomb = tmp_path / "bomb.npz"   # a member that claims to expand beyond the bound
    with zipfile.ZipFile(bomb, "w", compression=zipfile.ZIP_DEFLATED) as z:
        z.writestr("x.npy", b"")
    b = bytearray(bomb.read_bytes())
    i = b.rfind(b"PK\x01\x02")     # central directory: uncompressed size at +24
    b[i + 24:i + 28] = (MAX_ARRAY_BYTES + 1).to_bytes(4, "little")
    bomb.write_bytes(bytes(b))
    with pytest.raises(LocalizerError, match="expands to"):
        load_numpy(bomb)
    deep = tmp_path / "deep.mmwave.json"
    deep.write_text("[" * 100_000 + "]" * 100_000)
    with pytest.raises(LocalizerError, match="nested too deeply"):
        read_ti_config(deep)
    fifo = tmp_path / "radar.cfg"
    os.mkfifo(fifo)
    with pytest.raises(LocalizerError, match="FIFO"):
        read_ti_config(fifo)
    mat = tmp_path / "ext.mat"
    with h5py.File(mat, "w") as h:
        h.create_dataset("Data", shape=(8,), dtype="<f8", external=[(str(pk), 0, 64)])
    with pytest.raises(LocalizerError, match="external file"):
        read_tinyrad_mat(mat)

"""The radar-to-host wire protocol (one frame per chirp) and a resynchronizing pyserial reader.

A radar's MCU or FPGA streams each sampled chirp as one self-delimiting frame over USB-CDC, a
UART or any byte stream pyserial can open (``/dev/ttyACM0``, ``COM3``, ``socket://host:port``,
``rfc2217://...``, ``loop://``). The layout is specified in ``docs/serial-protocol.md``:

=======  ====  ==============  ===============================================================
offset   size  field           meaning
=======  ====  ==============  ===============================================================
0        4     magic           ``b"DFLY"`` (0x44 0x46 0x4C 0x59)
4        1     version         protocol version, 1
5        1     header_len      header length in bytes, 32
6        1     sample_format   1 = int16 real, 2 = int16 complex (I, Q interleaved)
7        1     tx_index        transmit antenna that fired (0-based)
8        4     sequence        frame counter, +1 per frame sent, wraps at 2**32
12       8     timestamp_ns    chirp start time on the radar's clock (ns)
20       4     n_samples       samples per channel
24       2     n_channels      receive channels
26       2     flags           reserved, 0 (receivers ignore it)
28       4     header_crc32    CRC-32 (zlib/IEEE 802.3) of bytes 0..27
32       P     payload         int16 little-endian, channel-major: ch0 s0..s(n-1), ch1 ...
32+P     4     payload_crc32   CRC-32 of the payload bytes
=======  ====  ==============  ===============================================================

All integers little-endian. The decoder (:class:`FrameDecoder`) trusts a header's lengths only
after its CRC and field checks pass, hands on a chirp only after its payload CRC passes, and after
any failure resumes the search for the magic word one byte after the failed one, so garbage,
dropped bytes and bit errors cost only the frames they touch. Every kind of failure is counted
in :class:`LinkStats`; sequence gaps are detected and logged.

References
----------
DragonFly paper, section 5 ("Sampling time"): 4096 samples × 8 channels per chirp, one chirp
every 3.4 ms, schedule Tx1-idle-Tx2-idle (13.6 ms cycle).
"""

from __future__ import annotations

import os
import queue
import struct
import threading
import time
import zlib
from collections import deque
from dataclasses import asdict, dataclass
from typing import Any, Callable, Iterator

import numpy as np

from .errors import LocalizerError

MAGIC = b"DFLY"
"""Magic word that starts every frame (4 bytes, ASCII ``DFLY``)."""

PROTOCOL_VERSION = 1
"""Version of the wire protocol this module speaks."""

FORMAT_INT16_REAL = 1
"""``sample_format`` code: one little-endian int16 per sample (real-sampled I channel)."""

FORMAT_INT16_COMPLEX = 2
"""``sample_format`` code: two little-endian int16 per sample, I then Q."""

SAMPLE_FORMATS = {FORMAT_INT16_REAL: "int16 real", FORMAT_INT16_COMPLEX: "int16 complex (I, Q)"}

HEADER = struct.Struct("<4sBBBBIQIHH")
"""The header fields before its CRC (28 bytes)."""

HEADER_LEN = HEADER.size + 4
"""Header length including its CRC-32 (32 bytes)."""

TRAILER_LEN = 4
"""Payload CRC-32 length (bytes)."""

MAX_CHANNELS = 1024
"""Largest channel count the decoder accepts before trusting a header."""

MAX_SAMPLES = 1 << 20
"""Largest per-channel sample count the decoder accepts before trusting a header."""

DEFAULT_MAX_PAYLOAD_BYTES = 16 << 20
"""Largest payload (bytes) the decoder will wait for by default (16 MiB)."""

_SEQ_MOD = 1 << 32


def crc32(data: bytes | bytearray | memoryview) -> int:
    """CRC-32 as used by the protocol (zlib / IEEE 802.3, reflected, init and xor-out 0xFFFFFFFF).

    Parameters
    ----------
    data : bytes-like

    Returns
    -------
    int
        Unsigned 32-bit CRC (``crc32(b"123456789") == 0xCBF43926``).
    """
    return zlib.crc32(data) & 0xFFFFFFFF


@dataclass(frozen=True)
class FrameHeader:
    """A decoded frame header (the wire fields, integers as sent).

    Parameters
    ----------
    sequence : int
        Frame counter (0 .. 2**32-1).
    timestamp_ns : int
        Chirp start time on the radar's clock (ns).
    tx_index : int
        Transmit antenna index (0 .. 255).
    n_channels, n_samples : int
        Receive channels and samples per channel.
    sample_format : int
        :data:`FORMAT_INT16_REAL` or :data:`FORMAT_INT16_COMPLEX`.
    version : int
        Protocol version.
    flags : int
        Reserved flag bits.
    """

    sequence: int
    timestamp_ns: int
    tx_index: int
    n_channels: int
    n_samples: int
    sample_format: int = FORMAT_INT16_REAL
    version: int = PROTOCOL_VERSION
    flags: int = 0

    @property
    def values_per_sample(self) -> int:
        """int16 values per sample: 1 (real) or 2 (complex)."""
        return 2 if self.sample_format == FORMAT_INT16_COMPLEX else 1

    @property
    def payload_bytes(self) -> int:
        """Payload length P = n_channels × n_samples × values × 2 (bytes)."""
        return self.n_channels * self.n_samples * self.values_per_sample * 2

    @property
    def frame_bytes(self) -> int:
        """Whole frame length, header + payload + CRC (bytes)."""
        return HEADER_LEN + self.payload_bytes + TRAILER_LEN

    def pack(self) -> bytes:
        """The 32 header bytes, CRC included."""
        head = HEADER.pack(MAGIC, self.version, HEADER_LEN, self.sample_format, self.tx_index,
                           self.sequence, self.timestamp_ns, self.n_samples, self.n_channels, self.flags)
        return head + struct.pack("<I", crc32(head))


@dataclass
class Chirp:
    """One chirp as received: samples, timing and where it came from.

    Parameters
    ----------
    samples : ndarray
        Shape (n_channels, n_samples): int16 counts for real sampling, complex64 (I + jQ counts)
        for complex sampling.
    t_s : float
        Chirp start time on the radar's clock, ``timestamp_ns`` × 1e-9 (s).
    tx_index : int
        Transmit antenna that fired.
    sequence : int
        Frame sequence number.
    timestamp_ns : int
        The wire timestamp (ns).
    received_s : float
        Host ``time.monotonic()`` when the block holding the frame's last byte was read (s).
    """

    samples: np.ndarray
    t_s: float
    tx_index: int
    sequence: int
    timestamp_ns: int
    received_s: float = 0.0


def _samples_to_payload(samples: np.ndarray) -> tuple[bytes, int]:
    a = np.asarray(samples)
    if a.ndim == 3 and a.shape[2] == 2 and not np.iscomplexobj(a):  # (I, Q) pairs, as in a capture file
        parts, fmt = a, FORMAT_INT16_COMPLEX
    elif a.ndim != 2:
        raise LocalizerError(f"chirp samples have shape {a.shape}; allowed: (n_channels, n_samples) real or "
                             "complex, or (n_channels, n_samples, 2) I/Q pairs")
    elif np.iscomplexobj(a):
        parts = np.stack([a.real, a.imag], axis=-1)
        fmt = FORMAT_INT16_COMPLEX
    else:
        parts = a
        fmt = FORMAT_INT16_REAL
    if parts.size and not np.all(np.isfinite(parts)):
        raise LocalizerError("chirp samples contain NaN or infinity; allowed: int16 counts")
    r = np.rint(parts)
    if parts.size and (np.any(r != parts) or r.min() < -32768 or r.max() > 32767):
        raise LocalizerError(f"chirp samples span {parts.min()} .. {parts.max()}; allowed: integer counts "
                             "in -32768 .. 32767 (the wire carries int16)")
    return r.astype("<i2").tobytes(), fmt


def encode_frame(samples: np.ndarray, *, sequence: int, timestamp_ns: int, tx_index: int, flags: int = 0) -> bytes:
    """One chirp as a wire frame.

    Parameters
    ----------
    samples : ndarray, shape (n_channels, n_samples) or (n_channels, n_samples, 2)
        Integer-valued counts in the int16 range: real (format 1), or complex I + jQ or (I, Q)
        pairs on the last axis (format 2).
    sequence : int
        Frame counter; taken modulo 2**32.
    timestamp_ns : int
        Chirp start time on the radar's clock (ns), 0 .. 2**64-1.
    tx_index : int
        Transmit antenna index, 0 .. 255.
    flags : int
        Reserved; 0 in protocol version 1.

    Returns
    -------
    bytes
        Header (32 bytes) + payload + payload CRC-32 (4 bytes).

    Raises
    ------
    LocalizerError
        If a field is out of range or a sample does not fit int16.
    """
    payload, fmt = _samples_to_payload(samples)
    n_ch, n_s = np.shape(samples)[:2]
    if not 1 <= n_ch <= min(MAX_CHANNELS, 0xFFFF):
        raise LocalizerError(f"n_channels = {n_ch}; allowed: 1 .. {MAX_CHANNELS}")
    if not 1 <= n_s <= MAX_SAMPLES:
        raise LocalizerError(f"n_samples = {n_s}; allowed: 1 .. {MAX_SAMPLES}")
    if not 0 <= int(tx_index) <= 255:
        raise LocalizerError(f"tx_index = {tx_index}; allowed: 0 .. 255 (idle slots are not sent)")
    if not 0 <= int(timestamp_ns) < 1 << 64:
        raise LocalizerError(f"timestamp_ns = {timestamp_ns}; allowed: 0 .. 2**64-1")
    if not 0 <= int(flags) <= 0xFFFF:
        raise LocalizerError(f"flags = {flags}; allowed: 0 .. 65535")
    hdr = FrameHeader(sequence=int(sequence) % _SEQ_MOD, timestamp_ns=int(timestamp_ns), tx_index=int(tx_index),
                      n_channels=int(n_ch), n_samples=int(n_s), sample_format=fmt, flags=int(flags))
    return b"".join((hdr.pack(), payload, struct.pack("<I", crc32(payload))))


def _parse_header(head: bytes | memoryview) -> tuple[FrameHeader | None, str]:
    """Parse and check 32 header bytes: (header, "") or (None, reason) with reason "crc" or "fields"."""
    fields = HEADER.unpack_from(head, 0)
    (stored,) = struct.unpack_from("<I", head, HEADER.size)
    if crc32(head[:HEADER.size]) != stored:
        return None, "crc"
    magic, version, header_len, fmt, tx, seq, ts, n_s, n_ch, flags = fields
    if (magic != MAGIC or version != PROTOCOL_VERSION or header_len != HEADER_LEN or fmt not in SAMPLE_FORMATS
            or not 1 <= n_ch <= MAX_CHANNELS or not 1 <= n_s <= MAX_SAMPLES):
        return None, "fields"
    return FrameHeader(sequence=seq, timestamp_ns=ts, tx_index=tx, n_channels=n_ch, n_samples=n_s,
                       sample_format=fmt, version=version, flags=flags), ""


def _payload_to_samples(payload: bytes | bytearray, hdr: FrameHeader) -> np.ndarray:
    a = np.frombuffer(payload, dtype="<i2")
    if hdr.sample_format == FORMAT_INT16_COMPLEX:
        a = a.reshape(hdr.n_channels, hdr.n_samples, 2)
        return (a[..., 0] + 1j * a[..., 1]).astype(np.complex64)
    return a.reshape(hdr.n_channels, hdr.n_samples).astype(np.int16, copy=False)


def decode_frame(frame: bytes) -> Chirp:
    """Decode exactly one complete frame, strictly (for tests, tools and the protocol example).

    Parameters
    ----------
    frame : bytes
        One whole frame, nothing before or after it.

    Returns
    -------
    Chirp

    Raises
    ------
    LocalizerError
        Naming the first check that fails (length, magic, header CRC, fields, payload CRC).
    """
    frame = bytes(frame)
    if len(frame) < HEADER_LEN + TRAILER_LEN:
        raise LocalizerError(f"frame is {len(frame)} bytes; allowed: at least {HEADER_LEN + TRAILER_LEN}")
    if frame[:4] != MAGIC:
        raise LocalizerError(f"frame starts with {frame[:4]!r}; allowed: magic word {MAGIC!r}")
    hdr, why = _parse_header(frame[:HEADER_LEN])
    if hdr is None:
        raise LocalizerError("frame header CRC-32 does not match" if why == "crc" else
                             f"frame header fields out of range (version {PROTOCOL_VERSION}, header_len {HEADER_LEN}, "
                             f"sample_format {sorted(SAMPLE_FORMATS)}, 1..{MAX_CHANNELS} channels, "
                             f"1..{MAX_SAMPLES} samples allowed)")
    if len(frame) != hdr.frame_bytes:
        raise LocalizerError(f"frame is {len(frame)} bytes but its header says {hdr.frame_bytes}")
    payload = frame[HEADER_LEN:HEADER_LEN + hdr.payload_bytes]
    (stored,) = struct.unpack_from("<I", frame, HEADER_LEN + hdr.payload_bytes)
    if crc32(payload) != stored:
        raise LocalizerError(f"payload CRC-32 is 0x{crc32(payload):08X} but the frame carries 0x{stored:08X}")
    return Chirp(samples=_payload_to_samples(payload, hdr), t_s=hdr.timestamp_ns * 1e-9, tx_index=hdr.tx_index,
                 sequence=hdr.sequence, timestamp_ns=hdr.timestamp_ns)


# --------------------------------------------------------------------------------------------------
@dataclass
class LinkStats:
    """Counters of one link session; every byte received is either in a frame or counted as skipped.

    Attributes
    ----------
    bytes_received : int
        Bytes fed to the decoder.
    frames_ok : int
        Frames that passed every check and were handed on.
    frames_wrong_shape : int
        Valid frames whose channel count, sample count, format or Tx index do not fit the
        expected radar (skipped whole, not handed on).
    header_crc_errors : int
        Magic words followed by a header whose CRC-32 fails (garbage, bit errors, dropped bytes).
    header_field_errors : int
        Headers with a valid CRC but an unsupported version, header length, format or size.
    payload_crc_errors : int
        Frames whose header is good but whose payload CRC-32 fails (corruption or dropped bytes).
    resyncs : int
        Times the decoder had to skip bytes to find the next good frame.
    bytes_skipped : int
        Bytes not part of any good frame (garbage, damaged frames, a partial first frame).
    bytes_in_frames : int
        Bytes of good frames (handed on or of the wrong shape).
    gaps : int
        Sequence discontinuities (one per run of missing frames).
    frames_missing : int
        Frames the sequence numbers say were sent but not received intact.
    sequence_restarts : int
        Sequence numbers that jumped backwards (radar restarted or reordered data).
    truncated_bytes : int
        Bytes of an incomplete frame left when the stream ended (a disconnect mid-frame).
    end_reason : str
        Why the stream ended: "" while running, "disconnected", "idle" or "stopped".
    started_s, last_s : float
        Host ``time.monotonic()`` of the first and the latest received block (s).
    min_offset_s : float
        Smallest host-minus-radar time seen, the reference of the lag (s).
    lag_s, max_lag_s : float
        Latest and largest lag (s), see :meth:`note_lag`.
    """

    bytes_received: int = 0
    frames_ok: int = 0
    frames_wrong_shape: int = 0
    header_crc_errors: int = 0
    header_field_errors: int = 0
    payload_crc_errors: int = 0
    resyncs: int = 0
    bytes_skipped: int = 0
    bytes_in_frames: int = 0
    gaps: int = 0
    frames_missing: int = 0
    sequence_restarts: int = 0
    truncated_bytes: int = 0
    end_reason: str = ""
    started_s: float = 0.0
    last_s: float = 0.0
    min_offset_s: float = float("inf")
    lag_s: float = 0.0
    max_lag_s: float = 0.0

    @property
    def errors(self) -> int:
        """All frame-level errors: header CRC, header fields, payload CRC and wrong shape."""
        return self.header_crc_errors + self.header_field_errors + self.payload_crc_errors + self.frames_wrong_shape

    @property
    def elapsed_s(self) -> float:
        """Host time from the first to the latest received block (s)."""
        return max(0.0, self.last_s - self.started_s)

    @property
    def frames_per_s(self) -> float:
        """Good frames per second of host time (1/s)."""
        return self.frames_ok / self.elapsed_s if self.elapsed_s > 0 else 0.0

    @property
    def throughput_mb_s(self) -> float:
        """Received bytes per second of host time (MB/s, 1 MB = 1e6 bytes)."""
        return self.bytes_received / self.elapsed_s / 1e6 if self.elapsed_s > 0 else 0.0

    def note_lag(self, t_s: float, now_s: float) -> float:
        """Update the lag from a chirp's radar time and the host time it was handled (s).

        The radar and host clocks have an unknown offset, so the lag is measured relative to the
        fastest delivery seen: ``(now - t) - min(now - t)``. It grows if the host falls behind.
        """
        off = now_s - t_s
        self.min_offset_s = min(self.min_offset_s, off)
        self.lag_s = off - self.min_offset_s
        self.max_lag_s = max(self.max_lag_s, self.lag_s)
        return self.lag_s

    def line(self) -> str:
        """One human-readable status line."""
        return (f"{self.frames_ok} frames ({self.frames_per_s:.1f}/s, {self.throughput_mb_s:.2f} MB/s), "
                f"errors {self.errors} (header crc {self.header_crc_errors}, fields {self.header_field_errors}, "
                f"payload crc {self.payload_crc_errors}, shape {self.frames_wrong_shape}), "
                f"gaps {self.gaps} ({self.frames_missing} missing), skipped {self.bytes_skipped} B, "
                f"lag {self.lag_s * 1e3:.1f} ms")

    def to_dict(self) -> dict[str, Any]:
        """Counters and derived rates as a JSON-friendly dict (keys carry units)."""
        d = asdict(self)
        d.pop("min_offset_s")
        d.update(errors=self.errors, elapsed_s=self.elapsed_s, frames_per_s=self.frames_per_s,
                 throughput_mb_s=self.throughput_mb_s)
        return d


@dataclass(frozen=True)
class Gap:
    """A run of missing frames: sequence numbers ``after + 1 .. after + missing`` never arrived intact."""

    after_sequence: int
    missing: int
    t_s: float


class FrameDecoder:
    """Incremental frame finder: feed it bytes in any pieces, get back the good chirps.

    Parameters
    ----------
    n_channels, n_samples : int, optional
        Expected channel and per-channel sample counts; frames that differ are counted in
        ``frames_wrong_shape`` and not handed on. None accepts any size within the limits.
    sample_format : int, optional
        Expected :data:`FORMAT_INT16_REAL` or :data:`FORMAT_INT16_COMPLEX`; None accepts either.
    n_tx : int, optional
        Number of transmit antennas; a frame with ``tx_index >= n_tx`` counts as wrong shape.
    max_payload_bytes : int
        Largest payload the decoder will wait for (bytes); a header asking for more is rejected.
    max_gap_log : int
        How many recent :class:`Gap` records to keep in ``gap_log``.
    """

    def __init__(self, n_channels: int | None = None, n_samples: int | None = None,
                 sample_format: int | None = None, *, n_tx: int | None = None,
                 max_payload_bytes: int = DEFAULT_MAX_PAYLOAD_BYTES, max_gap_log: int = 1000) -> None:
        if sample_format is not None and sample_format not in SAMPLE_FORMATS:
            raise LocalizerError(f"sample_format = {sample_format}; allowed: {sorted(SAMPLE_FORMATS)}")
        self.n_channels = n_channels
        self.n_samples = n_samples
        self.sample_format = sample_format
        self.n_tx = n_tx
        self.max_payload_bytes = int(max_payload_bytes)
        self.stats = LinkStats()
        self.gap_log: deque[Gap] = deque(maxlen=max_gap_log)
        self._buf = bytearray()
        self._last_seq: int | None = None
        self._skipping = False
        self._now = 0.0

    @property
    def pending_bytes(self) -> int:
        """Bytes held while waiting for the rest of a frame."""
        return len(self._buf)

    def _skip(self, n: int) -> None:
        if n > 0:
            self.stats.bytes_skipped += n
            self._skipping = True

    def _accept(self, hdr: FrameHeader) -> bool:
        """Sequence bookkeeping for a good frame; False if its shape is not the expected one."""
        st = self.stats
        if self._skipping:
            st.resyncs += 1
            self._skipping = False
        st.bytes_in_frames += hdr.frame_bytes
        if self._last_seq is not None:
            missing = (hdr.sequence - self._last_seq - 1) % _SEQ_MOD
            if missing >= _SEQ_MOD // 2:  # went backwards: restart, not a gap of 4 billion frames
                st.sequence_restarts += 1
            elif missing:
                st.gaps += 1
                st.frames_missing += missing
                self.gap_log.append(Gap(self._last_seq, missing, hdr.timestamp_ns * 1e-9))
        self._last_seq = hdr.sequence
        if ((self.n_channels is not None and hdr.n_channels != self.n_channels)
                or (self.n_samples is not None and hdr.n_samples != self.n_samples)
                or (self.sample_format is not None and hdr.sample_format != self.sample_format)
                or (self.n_tx is not None and hdr.tx_index >= self.n_tx)):
            st.frames_wrong_shape += 1
            return False
        st.frames_ok += 1
        return True

    def feed(self, data: bytes | bytearray | memoryview, now_s: float | None = None) -> list[Chirp]:
        """Add received bytes; return the chirps completed by them (possibly none).

        Parameters
        ----------
        data : bytes-like
            The next bytes of the stream, any length (0 is fine).
        now_s : float, optional
            Host time the bytes were read (s, ``time.monotonic()``); default now.

        Returns
        -------
        list of Chirp
            Chirps whose frames passed every check, in stream order.
        """
        now = time.monotonic() if now_s is None else float(now_s)
        st = self.stats
        if not st.started_s:
            st.started_s = now
        st.last_s = now
        st.bytes_received += len(data)
        buf = self._buf
        buf += data
        out: list[Chirp] = []
        pos = 0
        n = len(buf)
        while True:
            i = buf.find(MAGIC, pos)
            if i < 0:
                keep = next((k for k in (3, 2, 1) if n - pos >= k and MAGIC.startswith(bytes(buf[n - k:n]))), 0)
                self._skip(n - pos - keep)
                pos = n - keep
                break
            self._skip(i - pos)
            pos = i
            if n - pos < HEADER_LEN:
                break
            hdr, why = _parse_header(bytes(buf[pos:pos + HEADER_LEN]))
            if hdr is not None and hdr.payload_bytes > self.max_payload_bytes:
                hdr, why = None, "fields"
            if hdr is None:
                if why == "crc":
                    st.header_crc_errors += 1
                else:
                    st.header_field_errors += 1
                self._skip(1)
                pos += 1
                continue
            end = pos + hdr.frame_bytes
            if n < end:
                break
            p0 = pos + HEADER_LEN
            p1 = p0 + hdr.payload_bytes
            with memoryview(buf) as mv:
                ok = crc32(mv[p0:p1]) == struct.unpack_from("<I", mv, p1)[0]
            if not ok:
                st.payload_crc_errors += 1
                self._skip(1)
                pos += 1
                continue
            if self._accept(hdr):
                out.append(Chirp(samples=_payload_to_samples(buf[p0:p1], hdr), t_s=hdr.timestamp_ns * 1e-9,
                                 tx_index=hdr.tx_index, sequence=hdr.sequence, timestamp_ns=hdr.timestamp_ns,
                                 received_s=now))
            pos = end
        del buf[:pos]
        return out

    def finish(self) -> None:
        """End of stream: count what is left in the buffer as a truncated frame."""
        self.stats.truncated_bytes += len(self._buf)
        self._buf.clear()


# --------------------------------------------------------------------------------------------------
def open_port(url: str, *, baudrate: int = 3_000_000, timeout_s: float = 0.01, **kwargs: Any):
    """Open a pyserial port from any URL it accepts; a failure becomes a :class:`LocalizerError`.

    Parameters
    ----------
    url : str
        Device path or pyserial URL (``/dev/ttyACM0``, ``COM3``, ``socket://host:port``, ``loop://``).
    baudrate : int
        Line rate (bit/s) for a real UART; USB-CDC and ptys ignore it.
    timeout_s : float
        Read timeout (s): the longest one block read waits.

    Returns
    -------
    serial.SerialBase
    """
    import serial

    try:
        return serial.serial_for_url(url, baudrate=baudrate, timeout=timeout_s, **kwargs)
    except (serial.SerialException, OSError, ValueError) as exc:
        raise LocalizerError(f"--port {url!r}: cannot open it ({exc}); allowed: a serial device path or a "
                             "pyserial URL (socket://host:port, rfc2217://host:port, loop://, ...)") from None


class _BlockReader:
    """Large-block reads from an open pyserial port (shared by the reader thread and process)."""

    def __init__(self, port: Any, block_size: int) -> None:
        self.port = port
        self.block_size = int(block_size)
        self._deferred: BaseException | None = None
        # the OS serial back-ends report exact byte counts in in_waiting; URL handlers may only say 0/1
        self._exact_in_waiting = type(port).__module__ in ("serial.serialposix", "serial.serialwin32")

    def read(self) -> bytes:
        """Wait (≤ the read timeout) for a first byte, then take everything already waiting, up to a block.

        Reading only what has arrived keeps the latency at the transfer time instead of the read
        timeout, while a busy link still gives large blocks. An error after some bytes were read
        (the far end closing) is raised on the next call, so those bytes are not lost.
        """
        if self._deferred is not None:
            exc, self._deferred = self._deferred, None
            raise exc
        port = self.port
        data = port.read(1)
        if not data:
            return data
        buf = bytearray(data)
        try:
            while len(buf) < self.block_size:
                n = port.in_waiting
                if not n:
                    break
                if n == 1 and not self._exact_in_waiting:
                    # e.g. socket://, whose in_waiting only says "something is there": read without waiting
                    old = port.timeout
                    port.timeout = 0
                    try:
                        more = port.read(self.block_size - len(buf))
                    finally:
                        port.timeout = old
                    if not more:
                        break
                    buf += more
                else:
                    buf += port.read(min(n, self.block_size - len(buf)))
        except Exception as exc:  # noqa: BLE001 - re-raised by the next call
            self._deferred = exc
        return bytes(buf)


def _pump(blocks: _BlockReader, put: Callable[[Any], None], stop: Any, idle_timeout_s: float | None) -> None:
    """Read blocks until stop, disconnect or idle; ``put((bytes, t))`` each, then ``put((None, reason))``."""
    import serial

    last = time.monotonic()
    reason = "stopped"
    try:
        while not stop.is_set():
            try:
                data = blocks.read()
            except (serial.SerialException, OSError, ValueError, TypeError, AttributeError):
                reason = "disconnected"  # pyserial's EOF / EIO / closed-port errors
                break
            now = time.monotonic()
            if data:
                last = now
                put((data, now))
            elif idle_timeout_s is not None and now - last > idle_timeout_s:
                reason = "idle"
                break
    finally:
        put((None, reason))


def _reader_process(url: str, baudrate: int, timeout_s: float, block_size: int, idle_timeout_s: float | None,
                    q: Any, stop: Any) -> None:
    """Body of the reader process: open the port, report, pump blocks into ``q``."""
    try:
        port = open_port(url, baudrate=baudrate, timeout_s=timeout_s)
    except LocalizerError as exc:
        q.put(("error", str(exc)))
        return
    q.put(("open", getattr(port, "portstr", None) or url))
    parent = os.getppid()

    class _StopOrOrphaned:  # a reader whose parent was killed must not go on eating the radar's stream
        @staticmethod
        def is_set() -> bool:
            return stop.is_set() or os.getppid() != parent

    try:
        _pump(_BlockReader(port, block_size), q.put, _StopOrOrphaned, idle_timeout_s)
    finally:
        try:
            port.close()
        except Exception:  # noqa: BLE001 - a vanished device may not close; nothing to save
            pass


class SerialChirpReader:
    """Read chirps from a serial port or pyserial URL, in large blocks, on a background thread or process.

    Parameters
    ----------
    port : str or serial.SerialBase
        A pyserial URL / device path (opened with :func:`open_port`) or an open pyserial port.
    n_channels, n_samples, sample_format, n_tx : int, optional
        Expected frame shape (see :class:`FrameDecoder`); usually the radar profile's n_rx,
        n_samples, real/complex format and n_tx (see :meth:`for_profile`).
    block_size : int
        Largest block one read asks for (bytes).
    read_timeout_s : float
        Longest a block read waits for its bytes (s); bounds the reading latency.
    idle_timeout_s : float, optional
        End the run when no byte arrives for this long (s); None waits forever.
    max_payload_bytes : int
        See :class:`FrameDecoder`.
    baudrate : int
        Line rate for a real UART (bit/s).
    process : bool
        Drain the port in a separate process (``port`` must then be a URL string). The OS buffers
        of a pty or USB-CDC tty hold only ~1-7 ms of the paper's stream; a reader thread shares
        the interpreter lock with the pipeline, a reader process does not, so the radar is never
        throttled however busy the pipeline is (the backlog waits in the reader's memory). The
        process is started with multiprocessing's "spawn" (so it inherits no descriptors, which
        would hide a disconnect): a script using it needs the ``if __name__ == "__main__":`` guard.

    Notes
    -----
    Iterate :meth:`chirps` or :meth:`batches`. A disconnect (the device or pty going away, EOF,
    an OS error) ends the iteration cleanly with ``stats.end_reason == "disconnected"``; the
    reader never raises on the data it receives.
    """

    def __init__(self, port: Any, *, n_channels: int | None = None, n_samples: int | None = None,
                 sample_format: int | None = None, n_tx: int | None = None, block_size: int = 1 << 20,
                 read_timeout_s: float = 0.01,
                 idle_timeout_s: float | None = None, max_payload_bytes: int = DEFAULT_MAX_PAYLOAD_BYTES,
                 baudrate: int = 3_000_000, process: bool = False) -> None:
        self.decoder = FrameDecoder(n_channels, n_samples, sample_format, n_tx=n_tx,
                                    max_payload_bytes=max_payload_bytes)
        self.block_size = int(block_size)
        self.idle_timeout_s = idle_timeout_s
        self._thread: threading.Thread | None = None
        self._proc = None
        self.port = None
        self._owns = False
        if process:
            if not isinstance(port, str):
                raise LocalizerError("SerialChirpReader(process=True) needs the port as a URL or device path")
            import multiprocessing as mp

            # spawn, not fork: a forked child would inherit (and keep open) every descriptor of this
            # process, e.g. the far end of a pty, and so never see a disconnect
            ctx = mp.get_context("spawn")
            self._q = ctx.Queue()
            self._stop = ctx.Event()
            self._proc = ctx.Process(target=_reader_process, name="serial-reader", daemon=True,
                                     args=(port, baudrate, read_timeout_s, block_size, idle_timeout_s, self._q,
                                           self._stop))
            self._proc.start()
            t_end = time.monotonic() + 60.0
            while True:
                try:
                    kind, value = self._q.get(timeout=0.2)
                    break
                except queue.Empty:
                    if not self._proc.is_alive() or time.monotonic() > t_end:
                        self._proc.terminate()
                        raise LocalizerError(f"--port {port!r}: the reader process ended before opening it (exit code "
                                             f"{self._proc.exitcode}); the script starting it needs an "
                                             "`if __name__ == '__main__':` guard (multiprocessing spawn)") from None
            if kind == "error":
                self._proc.join(2)
                raise LocalizerError(value)
            self.url = value
        else:
            if isinstance(port, str):
                self.port = open_port(port, baudrate=baudrate, timeout_s=read_timeout_s)
                self._owns = True
            else:
                self.port = port
            self.url = getattr(self.port, "portstr", None) or str(port)
            self._q = queue.Queue()
            self._stop = threading.Event()

    @classmethod
    def for_profile(cls, port: Any, profile: Any, **kwargs: Any) -> "SerialChirpReader":
        """A reader expecting the frames of a :class:`~firmware_config.radar.RadarProfile`."""
        fmt = FORMAT_INT16_COMPLEX if profile.complex_sampling else FORMAT_INT16_REAL
        return cls(port, n_channels=profile.n_rx, n_samples=profile.n_samples, sample_format=fmt,
                   n_tx=profile.n_tx, **kwargs)

    @property
    def stats(self) -> LinkStats:
        """The decoder's :class:`LinkStats`."""
        return self.decoder.stats

    @property
    def gap_log(self) -> deque:
        """Recent :class:`Gap` records."""
        return self.decoder.gap_log

    def _start(self) -> None:
        if self._proc is None and self._thread is None:
            blocks = _BlockReader(self.port, self.block_size)
            self._thread = threading.Thread(target=_pump, name="serial-reader", daemon=True,
                                            args=(blocks, self._q.put, self._stop, self.idle_timeout_s))
            self._thread.start()

    def batches(self, heartbeat_s: float | None = None, max_batch: int = 64) -> Iterator[list[Chirp]]:
        """Yield lists of good chirps: everything decoded from the blocks that have arrived so far.

        When the consumer keeps up a list holds one chirp; when it falls behind, the backlog comes
        as one list (up to ``max_batch``) so that a block-wise consumer catches up.

        Parameters
        ----------
        heartbeat_s : float, optional
            If given, yield an empty list whenever no data arrived for this long (s), so the
            caller can flush or report while the link is quiet.
        max_batch : int
            Largest list yielded (chirps).
        """
        self._start()
        pending: list[Chirp] = []
        ended = False
        # a reader process that died without a word (killed) must not leave us waiting for ever
        wait = heartbeat_s if heartbeat_s is not None or self._proc is None else 0.5
        while not ended:
            try:
                item = self._q.get(timeout=wait)
            except queue.Empty:
                if self._proc is not None and not self._proc.is_alive():
                    item = (None, "disconnected")
                elif heartbeat_s is None:
                    continue
                else:
                    yield []
                    continue
            while True:
                data, now = item
                if data is None:
                    self.decoder.finish()
                    self.stats.end_reason = now
                    ended = True
                    break
                pending += self.decoder.feed(data, now)
                if len(pending) >= max_batch:
                    break
                try:
                    item = self._q.get_nowait()
                except queue.Empty:
                    break
            while pending:
                out, pending = pending[:max_batch], pending[max_batch:]
                yield out

    def chirps(self, heartbeat_s: float | None = None) -> Iterator[Chirp | None]:
        """Yield good chirps one by one as they arrive, until disconnect, idle timeout or :meth:`stop`.

        Parameters
        ----------
        heartbeat_s : float, optional
            If given, yield None whenever no data arrived for this long (s).
        """
        for batch in self.batches(heartbeat_s):
            if not batch:
                yield None
            yield from batch

    def stop(self) -> None:
        """Ask the reading thread or process to end; iteration then finishes with reason "stopped"."""
        self._stop.set()
        if self.port is not None:
            try:
                self.port.cancel_read()
            except Exception:  # noqa: BLE001 - not every pyserial backend can cancel
                pass

    def close(self) -> None:
        """Stop reading and close the port if this reader opened it."""
        self.stop()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        if self._proc is not None:
            self._proc.join(timeout=2.0)
            if self._proc.is_alive():
                self._proc.terminate()
                self._proc.join(timeout=2.0)
            self._q.cancel_join_thread()
        if self._owns:
            try:
                self.port.close()
            except Exception:  # noqa: BLE001 - closing a vanished device may fail; nothing to save
                pass

    def __enter__(self) -> "SerialChirpReader":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


# --------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Link:
    """A physical link and the payload rate it sustains in practice (bytes/s)."""

    name: str
    line_rate_bps: float
    usable_bytes_per_s: float
    note: str


LINKS: tuple[Link, ...] = (
    Link("UART 921.6 kbaud (8N1)", 921_600, 921_600 / 10, "10 line bits per byte"),
    Link("UART 3 Mbaud (8N1)", 3_000_000, 3_000_000 / 10, "FT232R/CP2102N class maximum"),
    Link("UART 12 Mbaud (8N1)", 12_000_000, 12_000_000 / 10, "FT232H maximum"),
    Link("USB 1.1 full-speed CDC (12 Mb/s)", 12e6, 19 * 64 * 1000, "19 bulk packets of 64 B per 1 ms frame at best; "
         "~1 MB/s in practice"),
    Link("100 Mb/s Ethernet (TCP)", 100e6, 100e6 / 8 * 1460 / 1538, "1460 B payload per 1538 B on the wire"),
    Link("USB 2.0 high-speed CDC (480 Mb/s)", 480e6, 30e6, "~30 MB/s sustained bulk with a good "
         "device stack (theoretical 53 MB/s: 13 × 512 B per 125 µs microframe)"),
    Link("Gigabit Ethernet (TCP)", 1e9, 1e9 / 8 * 1460 / 1538, "1460 B payload per 1538 B on the wire"),
    Link("USB 3 SuperSpeed (5 Gb/s)", 5e9, 350e6, "~350 MB/s sustained bulk"),
)
"""Links a radar might stream over, with sustained usable payload rates (bytes/s)."""


def frame_bytes_for(n_channels: int, n_samples: int, complex_sampling: bool = False) -> int:
    """Frame length for a chirp of this shape (bytes): 32 + n_ch × n_s × (2|4) + 4."""
    return HEADER_LEN + n_channels * n_samples * (4 if complex_sampling else 2) + TRAILER_LEN


def data_rates(profile: Any) -> dict[str, float]:
    """Wire data rates of a radar profile streamed in this protocol.

    Parameters
    ----------
    profile : firmware_config.radar.RadarProfile
        Uses n_rx, n_samples, complex_sampling, chirp_period_s and tx_schedule.

    Returns
    -------
    dict
        ``payload_bytes_per_chirp``, ``frame_bytes_per_chirp`` (bytes), ``sampled_fraction``
        (sampled slots / all slots), ``chirps_per_s`` (sampled chirps, 1/s),
        ``every_slot_mb_s`` (if every slot were sampled, MB/s), ``schedule_mb_s`` (the
        schedule's sampled slots only, MB/s), ``schedule_mbit_s`` (Mb/s), ``payload_only_every_slot_mb_s``
        (MB/s, samples without framing). 1 MB = 1e6 bytes.
    """
    values = 2 if profile.complex_sampling else 1
    payload = profile.n_rx * profile.n_samples * values * 2
    frame = payload + HEADER_LEN + TRAILER_LEN
    sched = tuple(profile.tx_schedule)
    frac = sum(1 for t in sched if t >= 0) / len(sched)
    per_slot = 1.0 / profile.chirp_period_s
    return {
        "payload_bytes_per_chirp": float(payload),
        "frame_bytes_per_chirp": float(frame),
        "sampled_fraction": frac,
        "chirps_per_s": per_slot * frac,
        "payload_only_every_slot_mb_s": payload * per_slot / 1e6,
        "every_slot_mb_s": frame * per_slot / 1e6,
        "schedule_mb_s": frame * per_slot * frac / 1e6,
        "schedule_mbit_s": frame * per_slot * frac * 8 / 1e6,
    }


def _verdict(load: float) -> str:
    return "yes" if load <= 0.7 else "marginal" if load <= 1.0 else "no"


def link_table(profile: Any, links: tuple[Link, ...] = LINKS) -> list[dict[str, Any]]:
    """Which links carry a profile's stream: one row per link with the load it would see.

    Returns
    -------
    list of dict
        ``link``, ``usable_mb_s`` (MB/s), ``load_schedule`` and ``load_every_slot`` (stream rate
        as a fraction of the usable rate, for the schedule's sampled slots and for every slot),
        ``schedule`` and ``every_slot`` verdicts: ``"yes"`` (load ≤ 0.7, headroom for bursts and
        retries), ``"marginal"`` (0.7 .. 1) or ``"no"`` (> 1), and ``note``.
    """
    r = data_rates(profile)
    rows = []
    for ln in links:
        u = ln.usable_bytes_per_s / 1e6
        ls, le = r["schedule_mb_s"] / u, r["every_slot_mb_s"] / u
        rows.append({"link": ln.name, "usable_mb_s": u, "load_schedule": ls, "load_every_slot": le,
                     "schedule": _verdict(ls), "every_slot": _verdict(le), "note": ln.note})
    return rows


# --------------------------------------------------------------------------------------------------
def example_frame() -> tuple[dict[str, Any], bytes]:
    """The worked example of ``docs/serial-protocol.md``: a 2-channel, 3-sample real chirp.

    Returns
    -------
    (fields, frame)
        The values encoded (samples as nested lists of counts) and the frame bytes.
    """
    samples = np.array([[1, -2, 300], [-1024, 2047, -2048]], dtype=np.int16)
    fields = {"sequence": 7, "timestamp_ns": 6_826_667, "tx_index": 1, "samples": samples.tolist()}
    return fields, encode_frame(samples, sequence=7, timestamp_ns=6_826_667, tx_index=1)


def hexdump(data: bytes, width: int = 16) -> str:
    """Offset + hex lines, ``width`` bytes a line (the format used in the protocol document)."""
    return "\n".join(f"{i:04x}  " + " ".join(f"{b:02x}" for b in data[i:i + width])
                     for i in range(0, len(data), width))

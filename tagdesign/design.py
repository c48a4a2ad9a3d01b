"""The tag design file: TOML in, a validated :class:`Design` of SI values out.

A design file describes one tag: operating frequency, lens, pixel array, board, switch,
oscillator and the radar it is meant for. Units live in the key names (``focal_length_mm``,
``f_mod_khz``); inside the toolkit everything is SI (m, Hz, s, rad).

Loading validates every key. Bad input raises :class:`DesignError`, whose message names the
file, the key, the value and what is allowed; suspicious-but-usable input emits a
:class:`DesignWarning` that says how to fix it.
"""

from __future__ import annotations

import difflib
import math
import tomllib
import warnings
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, Mapping

from firmware_config.errors import FirmwareConfigError
from firmware_config.radar import C0, RadarProfile, get_profile, uniform_line
from lens.equations import lens_geometry
from lens.errors import LensError, LensWarning
from lens.materials import Material, get_material
from lens.raytrace import check_clear_aperture
from pixel_array.errors import ArrayError
from pixel_array.materials import Substrate, get_substrate

from .design_schema import (MAX_DESIGN_BYTES, MAX_FOV_CANDIDATES, MAX_PIXELS, MAX_STRING_CHARS,  # noqa: F401
                            MAX_TX_SLOTS, MIN_FEATURE_MM, NUM, REQUIRED_SECTIONS, SCHEMA, SCHEMA_VERSION, VIA_TYPES,
                            Key)
from .errors import DesignError, DesignWarning

DEFAULT_DESIGN_NAME = "dragonfly-24ghz.toml"


def default_design_path() -> Path:
    """Path of the built-in default design (the paper's 24 GHz tag and its radar)."""
    return Path(str(resources.files("tagdesign") / "data" / DEFAULT_DESIGN_NAME))


def default_design_text() -> str:
    """Text of the built-in default design file, comments included (used by ``tagdesign init``)."""
    return default_design_path().read_text(encoding="utf-8")


# --------------------------------------------------------------------------------------------
# The validated design (SI)
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class TagSpec:
    """Operating point. ``frequency_hz``: carrier (Hz); ``f_mod_hz``: modulation frequency (Hz)."""

    frequency_hz: float
    f_mod_hz: float

    @property
    def wavelength_m(self) -> float:
        """Free-space wavelength at the carrier (m)."""
        return C0 / self.frequency_hz


@dataclass(frozen=True)
class LensSpec:
    """Lens parameters (SI): material, design focal length F (m), clear aperture D (m), rim width (m).

    ``radius_from`` says what F means (see :mod:`lens.equations`); ``edge_thickness_m`` is the
    thickness at the aperture edge and of the rim (m); ``center_thickness_m``, if given, replaces it.
    """

    material: Material
    focal_length_m: float
    aperture_m: float
    rim_m: float = 0.0
    radius_from: str = "eq13"
    edge_thickness_m: float = 1.0e-3
    center_thickness_m: float | None = None
    beam_pull_per_rad2: float | None = None
    """Full-wave pull of the beams towards the axis (rad⁻²); None = the measured default,
    :data:`pixel_array.beams.FULLWAVE_BEAM_PULL_PER_RAD2`."""


@dataclass(frozen=True)
class ArraySpec:
    """Pixel grid: pitch (m), pixel count or target full field of view (rad), board distance (m)."""

    pitch_m: float
    pixel_count: int | None = None
    field_of_view_rad: float | None = None
    distance_m: float | None = None


@dataclass(frozen=True)
class BoardSpec:
    """PCB: substrate, patch dielectric thickness (m), outline width and height (m), and the
    dielectric between the ground plane and the bottom (switch) layer (m) that carries the λ/4 stub."""

    substrate: Substrate
    thickness_m: float
    width_m: float
    height_m: float
    bottom_dielectric_m: float = 0.254e-3


@dataclass(frozen=True)
class FabSpec:
    """The board house's design rules (SI): track, space, drill, annular ring, edge clearance, mask
    expansion (m), the via spans it makes and the rule set's name (``[fab]``)."""

    board_house: str = "generic advanced RF (controlled-depth blind vias)"
    min_trace_m: float = 0.1e-3
    min_space_m: float = 0.1e-3
    min_drill_m: float = 0.15e-3
    min_annular_ring_m: float = 0.1e-3
    min_edge_clearance_m: float = 0.3e-3
    mask_expansion_m: float = 0.05e-3
    via_types: tuple[str, ...] = ("through", "blind")

    def rules(self):
        """The same rules as :class:`pixel_array.fab.FabRules`."""
        from pixel_array.fab import FabRules

        return FabRules(min_trace_m=self.min_trace_m, min_space_m=self.min_space_m, min_drill_m=self.min_drill_m,
                        min_annular_ring_m=self.min_annular_ring_m, min_edge_clearance_m=self.min_edge_clearance_m,
                        via_types=self.via_types, mask_expansion_m=self.mask_expansion_m, name=self.board_house)


@dataclass(frozen=True)
class SwitchSpec:
    """Switch part and optional measured Touchstone files (absolute paths) for its two states."""

    part: str = "CE3520K3"
    s2p_on: Path | None = None
    s2p_off: Path | None = None


@dataclass(frozen=True)
class OscillatorSpec:
    """Oscillator part, R_SET resistor series, supply voltage (V), tolerances and power (SI).

    ``resistor_tolerance`` is a fraction (None: the series' own), ``resistor_tcr_per_c`` in 1/°C,
    temperatures in °C, ``extra_tolerance`` a fraction, ``cell_capacity_c`` in coulombs (None: the
    cell's nominal), ``load_capacitance_f`` in F, ``regulator_quiescent_a`` in A.
    """

    part: str = "LTC6906"
    resistor_series: str = "E96"
    supply_v: float = 1.8
    resistor_tolerance: float | None = None
    resistor_tcr_per_c: float = 100e-6
    temp_min_c: float = 0.0
    temp_max_c: float = 70.0
    extra_tolerance: float = 0.0
    cell: str = "CR2032"
    cell_capacity_c: float | None = None
    load_capacitance_f: float = 0.0
    regulator_quiescent_a: float = 0.0


LINK_TERM_KEYS = ("lens_loss", "lens_reflection", "patch_efficiency", "cross_pol_conversion", "modulation_efficiency",
                  "square_wave_fundamental")
"""The link budget's standard terms, in the order the signal meets them; ``[link] <key>_db`` overrides each."""


@dataclass(frozen=True)
class LinkSpec:
    """The ``[link]`` section: budget overrides and detector settings.

    Attributes
    ----------
    overrides_db : tuple of (str, float)
        ``(term key, value (dB))`` for each ``[link] <key>_db`` the file sets, in :data:`LINK_TERM_KEYS` order.
    duty_cycle : float
        Switch drive duty cycle (0..1, a fraction).
    patch_xpd_db : float
        Cross-polar discrimination of the pixel patch (dB).
    window : str
        Range-FFT window name.
    false_alarm_probability, detection_probability : float
        Detector settings per range cell (for the maximum range).
    detection_snr_db : float or None
        Override of the required per-bin SNR after the window (dB).
    min_power_from : str
        ``auto``, ``profile`` or ``receiver``: where the range's P_r,min comes from.
    """

    overrides_db: tuple[tuple[str, float], ...] = ()
    duty_cycle: float = 0.5
    patch_xpd_db: float = 20.0
    window: str = "hann"
    false_alarm_probability: float = 1e-6
    detection_probability: float = 0.9
    detection_snr_db: float | None = None
    min_power_from: str = "auto"


@dataclass(frozen=True)
class VerifySpec:
    """The ``[verify]`` section (bench acceptance tolerances), SI.

    Attributes
    ----------
    f_mod_tolerance : float or None
        f_m window half-width around the planned resistor's nominal (fraction); None: the LTC6906
        worst-case window of ``[oscillator]``.
    range_tolerance_m : float
        Allowed |median range − bench distance| (m).
    azimuth_tolerance_rad, elevation_tolerance_rad : float
        Allowed |median angle − bench| (rad).
    snr_tolerance_db : float
        How far the SNR may fall below the prediction (dB).
    rcs_tolerance_db : float
        Allowed |measured − predicted RCS| (dB).
    min_detection_fraction : float
        Fraction of chirps the tag must be detected on.
    required_range_m : float or None
        Maximum range the tag must reach (m); None: reported only.
    coverage_tolerance_rad : float
        Allowed |measured − predicted coverage angle| on a turntable (rad).
    s11_max_db : float
        Patch |S11| at the carrier must be below this (dB).
    switch_tolerance_db : float
        How far the switch modulation efficiency may fall below the model (dB).
    pair_threshold_db : float
        f_m ± f_b pair search threshold above the noise floor (dB).
    """

    f_mod_tolerance: float | None = None
    range_tolerance_m: float = 0.10
    azimuth_tolerance_rad: float = math.radians(2.0)
    elevation_tolerance_rad: float = math.radians(3.0)
    snr_tolerance_db: float = 3.0
    rcs_tolerance_db: float = 2.0
    min_detection_fraction: float = 0.95
    required_range_m: float | None = None
    coverage_tolerance_rad: float = math.radians(15.0)
    s11_max_db: float = -10.0
    switch_tolerance_db: float = 3.0
    pair_threshold_db: float = 8.0


@dataclass(frozen=True)
class Design:
    """A validated tag design, SI units throughout.

    Every section is a typed spec; no module reads settings from the parsed file. ``raw`` keeps
    the file's validated values (file units, defaults filled in) only so that a variant of a
    design can be made with :func:`parse_design`; ``source`` is the file it came from (None for
    the built-in default read from memory).
    """

    name: str
    tag: TagSpec
    lens: LensSpec
    array: ArraySpec
    board: BoardSpec
    switch: SwitchSpec
    oscillator: OscillatorSpec
    radar: RadarProfile
    link: LinkSpec = field(default_factory=LinkSpec)
    verify: VerifySpec = field(default_factory=VerifySpec)
    fab: FabSpec = field(default_factory=FabSpec)
    source: Path | None = None
    raw: Mapping[str, Any] = field(default_factory=dict, compare=False, hash=False)

    @property
    def source_label(self) -> str:
        """The file name used in messages."""
        if self.source is None or self.source == default_design_path():
            return f"built-in default ({DEFAULT_DESIGN_NAME})"
        return str(self.source)


# --------------------------------------------------------------------------------------------
# Loading
# --------------------------------------------------------------------------------------------
def load_design(path: str | Path | None = None) -> Design:
    """Load and validate a design file.

    Parameters
    ----------
    path : str or Path, optional
        TOML design file. ``None`` loads the built-in default (``examples/dragonfly-24ghz.toml``).

    Returns
    -------
    Design
        Validated design in SI units.

    Raises
    ------
    DesignError
        If the file is missing or unreadable, is not valid TOML, or any key is missing, of the
        wrong type, unknown, or outside its allowed range.
    """
    p = Path(path) if path is not None else default_design_path()
    text = _read_design_text(p)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise DesignError(str(p), None, None, "valid TOML", problem=f"not valid TOML: {exc}") from None
    except RecursionError:
        raise DesignError(str(p), None, None, "valid TOML nested a few levels deep (a design nests 2)",
                          problem="nested too deeply") from None
    return parse_design(data, source=p)


def _read_design_text(p: Path) -> str:
    """The text of design file ``p``: a regular file of at most :data:`MAX_DESIGN_BYTES`, UTF-8 (a BOM is allowed).

    The file's type is checked before it is opened and it is opened non-blocking, so a FIFO, a
    device (``/dev/zero``, ``/dev/urandom``) or a directory is refused at once instead of hanging or
    filling memory.
    """
    import os
    import stat

    try:
        st = os.stat(p)
    except FileNotFoundError:
        raise DesignError(str(p), None, None, "an existing TOML design file (tagdesign init FILE writes one)",
                          problem="file not found") from None
    except (OSError, ValueError) as exc:
        raise DesignError(str(p), None, None, "a readable TOML design file",
                          problem=f"cannot read ({getattr(exc, 'strerror', None) or exc})") from None
    if stat.S_ISDIR(st.st_mode):
        raise DesignError(str(p), None, None, "a TOML design file, not a directory", problem="is a directory")
    if not stat.S_ISREG(st.st_mode):
        raise DesignError(str(p), None, None, "a regular TOML design file",
                          problem="not a regular file (a device, FIFO or socket)")
    if st.st_size > MAX_DESIGN_BYTES:
        raise DesignError(str(p), None, None, f"a design file of at most {MAX_DESIGN_BYTES >> 20} MiB",
                          problem=f"too large ({st.st_size} bytes)")
    try:
        fd = os.open(p, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
        with os.fdopen(fd, "rb") as fh:
            if not stat.S_ISREG(os.fstat(fh.fileno()).st_mode):   # replaced between stat and open
                raise DesignError(str(p), None, None, "a regular TOML design file", problem="not a regular file")
            raw = fh.read(MAX_DESIGN_BYTES + 1)
    except OSError as exc:
        raise DesignError(str(p), None, None, "a readable TOML design file",
                          problem=f"cannot read ({exc.strerror or exc})") from None
    if len(raw) > MAX_DESIGN_BYTES:
        raise DesignError(str(p), None, None, f"a design file of at most {MAX_DESIGN_BYTES >> 20} MiB",
                          problem="too large")
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise DesignError(str(p), None, None, "a UTF-8 TOML file",
                          problem=f"not UTF-8 text (byte {exc.start})") from None


def parse_design(data: Mapping[str, Any], source: Path | str | None = None) -> Design:
    """Validate an already-parsed design mapping (as from :func:`tomllib.loads`).

    Parameters
    ----------
    data : mapping
        Sections and keys in file units.
    source : Path or str, optional
        File the data came from, for messages; relative Touchstone paths resolve against it.

    Returns
    -------
    Design

    Raises
    ------
    DesignError
        On any invalid key (see :func:`load_design`).
    """
    src = str(source) if source is not None else "<design>"
    base_dir = Path(source).parent if source is not None else Path.cwd()
    sections: dict[str, dict[str, Any]] = {"": {}}
    for k, v in data.items():
        if isinstance(v, dict):
            if k not in SCHEMA or k == "":
                _unknown(src, k, None, list(s for s in SCHEMA if s))
            sections[k] = dict(v)
        else:
            sections[""][k] = v

    for sec in REQUIRED_SECTIONS:
        if sec not in sections:
            raise DesignError(src, f"[{sec}]", None, f"a [{sec}] section", problem="section missing")

    checked: dict[str, dict[str, Any]] = {}
    for sec, keys in SCHEMA.items():
        given = sections.get(sec, {})
        out: dict[str, Any] = {}
        for k, v in given.items():
            if k not in keys:
                _unknown(src, k, sec, list(keys))
            out[k] = _check_value(src, sec, k, v, keys[k])
        for k, spec in keys.items():
            if k not in out:
                if spec.required:
                    raise DesignError(src, _label(sec, k), None, f"{spec.doc}, {_range_text(spec)}",
                                      problem="missing")
                if spec.default is not None:
                    out[k] = spec.default
        checked[sec] = out

    if checked[""].get("schema_version", SCHEMA_VERSION) != SCHEMA_VERSION:
        raise DesignError(src, "schema_version", checked[""]["schema_version"], f"{SCHEMA_VERSION}")

    tag = TagSpec(frequency_hz=checked["tag"]["frequency_ghz"] * 1e9, f_mod_hz=checked["tag"]["f_mod_khz"] * 1e3)
    lens = _lens(src, checked["lens"])
    array = _array(src, checked["array"], lens)
    board = _board(src, checked["board"])
    switch = _switch(src, checked["switch"], base_dir)
    osc = _oscillator(src, checked["oscillator"])
    radar = _radar(src, checked["radar"])
    link = _link(src, checked["link"], radar)
    verify = _verify(checked["verify"])
    fab = _fab(src, checked["fab"])
    _check_radar_sees_tag(src, tag, radar)
    _check_sizes(src, array, board)
    if board.width_m < lens.aperture_m or board.height_m < lens.aperture_m * 0.999:
        warnings.warn(
            f"{src}: [board] {board.width_m * 1e3:g} x {board.height_m * 1e3:g} mm is smaller than the "
            f"{lens.aperture_m * 1e3:g} mm lens aperture; the holder will overhang the board. "
            "Enlarge width_mm/height_mm or reduce [lens] aperture_mm.", DesignWarning, stacklevel=2)
    return Design(
        name=checked[""].get("name", "tag"), tag=tag, lens=lens, array=array, board=board, switch=switch,
        oscillator=osc, radar=radar, link=link, verify=verify, fab=fab,
        source=Path(source) if source is not None else None,
        raw={k: v for k, v in checked.items()},
    )


# --------------------------------------------------------------------------------------------
# Helpers
# --------------------------------------------------------------------------------------------
def _label(sec: str, key: str) -> str:
    return f"[{sec}] {key}" if sec else key


def _unknown(src: str, key: str, sec: str | None, allowed: list[str]) -> None:
    close = difflib.get_close_matches(key, allowed, n=1, cutoff=0.6)
    hint = f"did you mean {close[0]!r}? " if close else ""
    where = _label(sec, key) if sec is not None else f"[{key}]"
    raise DesignError(src, where, None, f"{hint}known {'keys' if sec is not None else 'sections'}: "
                      f"{', '.join(a for a in allowed if a)}", problem="unknown key" if sec is not None else "unknown section")


def _range_text(spec: Key) -> str:
    parts = []
    if spec.choices:
        return "one of " + ", ".join(spec.choices)
    if spec.gt is not None:
        parts.append(f"> {spec.gt:g}")
    if spec.ge is not None:
        parts.append(f">= {spec.ge:g}")
    if spec.lt is not None:
        parts.append(f"< {spec.lt:g}")
    if spec.le is not None:
        parts.append(f"<= {spec.le:g}")
    return " and ".join(parts) if parts else "any value"


def _type_name(t: type | tuple[type, ...]) -> str:
    if t == NUM:
        return "a number"
    return {int: "an integer", str: "a string", bool: "true or false", list: "a list"}.get(t, str(t))


def _check_value(src: str, sec: str, key: str, value: Any, spec: Key) -> Any:
    label = _label(sec, key)
    ok_type = isinstance(value, spec.type) and not (isinstance(value, bool) and spec.type in (NUM, int))
    if not ok_type:
        raise DesignError(src, label, value, f"{_type_name(spec.type)} ({spec.doc})", problem="wrong type")
    if isinstance(value, str):
        limit = 4096 if key.startswith("s2p_") else MAX_STRING_CHARS
        if len(value) > limit or "\x00" in value:
            raise DesignError(src, label, value, f"a string of at most {limit} characters without NUL ({spec.doc})",
                              problem="too long" if len(value) > limit else "invalid string")
    if isinstance(value, list) and len(value) > MAX_TX_SLOTS:
        raise DesignError(src, label, f"a list of {len(value)} items", f"at most {MAX_TX_SLOTS} items ({spec.doc})",
                          problem="too long")
    if spec.choices is not None and value not in spec.choices:
        close = difflib.get_close_matches(str(value), spec.choices, n=1, cutoff=0.5)
        hint = f"did you mean {close[0]!r}? " if close else ""
        raise DesignError(src, label, value, f"{hint}one of {', '.join(spec.choices)}")
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        if isinstance(value, int) and value.bit_length() > 1000:   # beyond any float (about 1e308)
            raise DesignError(src, label, f"an integer of {len(str(abs(value)))} digits",
                              f"{_range_text(spec)} ({spec.doc})", problem="out of range")
        if not math.isfinite(value):
            raise DesignError(src, label, value, f"a finite number, {_range_text(spec)}")
        bad = ((spec.gt is not None and not value > spec.gt) or (spec.ge is not None and not value >= spec.ge)
               or (spec.lt is not None and not value < spec.lt) or (spec.le is not None and not value <= spec.le))
        if bad:
            raise DesignError(src, label, value, f"{_range_text(spec)} ({spec.doc})", problem="out of range")
        if spec.type == NUM:
            value = float(value)
    return value


def _lens(src: str, d: dict[str, Any]) -> LensSpec:
    name = d["material"]
    if name.lower() == "custom":
        for k in ("eps_r", "loss_tangent", "density_g_cm3"):
            if k not in d:
                raise DesignError(src, f"[lens] {k}", None, "a value when material = \"custom\"", problem="missing")
        mat = Material("custom", d["eps_r"], d["loss_tangent"], d["density_g_cm3"] * 1000.0, f"design file {src}")
    else:
        try:
            mat = get_material(name)
        except LensError as exc:
            raise DesignError(src, "[lens] material", name, str(exc).split("; allowed: ")[-1]) from None
        extra = [k for k in ("eps_r", "loss_tangent", "density_g_cm3") if k in d]
        if extra:
            mat = Material(mat.name + " (modified)", d.get("eps_r", mat.eps_r), d.get("loss_tangent", mat.loss_tangent),
                           d.get("density_g_cm3", mat.density_kg_m3 / 1000.0) * 1000.0, mat.source + "; overridden in " + src)
    if "edge_thickness_mm" in d and "center_thickness_mm" in d:
        raise DesignError(src, "[lens] edge_thickness_mm / center_thickness_mm", "both given", "at most one of the two")
    for k in ("edge_thickness_mm", "rim_mm"):
        if 0.0 < d.get(k, 0.0) < MIN_FEATURE_MM:
            raise DesignError(src, f"[lens] {k}", d[k], f"0 or >= {MIN_FEATURE_MM:g} mm (the smallest feature the "
                              "CAD kernel and the STL tolerance resolve)", problem="too thin for the CAD")
    spec = LensSpec(material=mat, focal_length_m=d["focal_length_mm"] * 1e-3, aperture_m=d["aperture_mm"] * 1e-3,
                    rim_m=d.get("rim_mm", 0.0) * 1e-3, radius_from=d.get("radius_from", "eq13"),
                    edge_thickness_m=d.get("edge_thickness_mm", 1.0) * 1e-3,
                    center_thickness_m=d["center_thickness_mm"] * 1e-3 if "center_thickness_mm" in d else None,
                    beam_pull_per_rad2=d.get("beam_pull_per_rad2"))
    # An impossible lens (aperture wider than the sphere, negative edge thickness, unreachable focal
    # length) is bad input: report it against the design-file key it comes from.
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", LensWarning)
            geom = lens_geometry(mat.eps_r, spec.focal_length_m, spec.aperture_m, spec.rim_m,
                                 radius_from=spec.radius_from, edge_thickness_m=spec.edge_thickness_m,
                                 center_thickness_m=spec.center_thickness_m)
            check_clear_aperture(geom)
        te_mm = float(geom.edge_thickness_m) * 1e3
        if "center_thickness_mm" in d and 1e-6 < te_mm < MIN_FEATURE_MM:
            raise DesignError(src, "[lens] center_thickness_mm", d["center_thickness_mm"],
                              f"a centre thickness leaving an edge of 0 or >= {MIN_FEATURE_MM:g} mm "
                              f"(it leaves {te_mm:.3g} mm)", problem="too thin for the CAD")
        for w in caught:
            msg = str(w.message).removeprefix("lens: ")
            warnings.warn(f"{src}: [lens] {msg}", DesignWarning, stacklevel=4)
    except LensError as exc:
        key = _LENS_KEYS.get(exc.parameter or "", "focal_length_mm")
        value = d.get(key, mat.eps_r if key == "eps_r" else None)
        raise DesignError(src, f"[lens] {key}", value, str(exc), problem="impossible lens") from None
    return spec


_LENS_KEYS = {"aperture_m": "aperture_mm", "focal_length_m": "focal_length_mm", "rim_m": "rim_mm",
              "edge_thickness_m": "edge_thickness_mm", "center_thickness_m": "center_thickness_mm", "eps_r": "eps_r",
              "radius_from": "radius_from"}


def _array(src: str, d: dict[str, Any], lens: LensSpec) -> ArraySpec:
    has_n, has_fov = "pixel_count" in d, "field_of_view_deg" in d
    if has_n == has_fov:
        raise DesignError(src, "[array] pixel_count / field_of_view_deg",
                          f"{'both' if has_n else 'neither'} given", "exactly one of the two")
    pitch = d["pitch_mm"] * 1e-3
    if pitch >= lens.aperture_m:
        raise DesignError(src, "[array] pitch_mm", d["pitch_mm"],
                          f"smaller than the lens aperture ([lens] aperture_mm = {lens.aperture_m * 1e3:g})",
                          problem="out of range")
    return ArraySpec(pitch_m=pitch, pixel_count=d.get("pixel_count"),
                     field_of_view_rad=math.radians(d["field_of_view_deg"]) if has_fov else None,
                     distance_m=d["distance_mm"] * 1e-3 if "distance_mm" in d else None)


def _board(src: str, d: dict[str, Any]) -> BoardSpec:
    name = d.get("substrate", "RO4350B")
    if name.lower() == "custom":
        for k in ("eps_r", "loss_tangent"):
            if k not in d:
                raise DesignError(src, f"[board] {k}", None, "a value when substrate = \"custom\"", problem="missing")
        sub = Substrate("custom", d["eps_r"], d["loss_tangent"], f"design file {src}")
    else:
        try:
            sub = get_substrate(name)
        except ArrayError as exc:
            raise DesignError(src, "[board] substrate", name, str(exc).split("; allowed: ")[-1]) from None
        if "eps_r" in d or "loss_tangent" in d:
            sub = Substrate(sub.name + " (modified)", d.get("eps_r", sub.eps_r), d.get("loss_tangent", sub.loss_tangent),
                            sub.source + "; overridden in " + src)
    return BoardSpec(substrate=sub, thickness_m=d["thickness_mm"] * 1e-3,
                     width_m=d.get("width_mm", 74.6) * 1e-3, height_m=d.get("height_mm", 60.0) * 1e-3,
                     bottom_dielectric_m=d["bottom_dielectric_mm"] * 1e-3)


def _link(src: str, d: dict[str, Any], radar: RadarProfile) -> LinkSpec:
    s = LinkSpec(
        overrides_db=tuple((k, float(d[f"{k}_db"])) for k in LINK_TERM_KEYS if f"{k}_db" in d),
        duty_cycle=float(d["duty_cycle"]), patch_xpd_db=float(d["patch_xpd_db"]), window=str(d["window"]),
        false_alarm_probability=float(d["false_alarm_probability"]),
        detection_probability=float(d["detection_probability"]),
        detection_snr_db=float(d["detection_snr_db"]) if "detection_snr_db" in d else None,
        min_power_from=str(d["min_power_from"]))
    if not s.false_alarm_probability < s.detection_probability:
        raise DesignError(src, "[link] false_alarm_probability", s.false_alarm_probability,
                          f"below [link] detection_probability = {s.detection_probability:g}")
    if s.min_power_from == "profile" and radar.min_received_power_dbm is None:
        raise DesignError(src, "[link] min_power_from", "profile",
                          f"'receiver' or 'auto': radar profile {radar.name!r} states no min_received_power_dbm "
                          "(set [radar] min_received_power_dbm)", problem="the radar states no minimum power")
    return s


def _verify(d: dict[str, Any]) -> VerifySpec:
    opt = lambda k, scale=1.0: float(d[k]) * scale if k in d else None  # noqa: E731
    return VerifySpec(
        f_mod_tolerance=opt("f_mod_tolerance_pct", 1e-2), range_tolerance_m=float(d["range_tolerance_m"]),
        azimuth_tolerance_rad=math.radians(d["azimuth_tolerance_deg"]),
        elevation_tolerance_rad=math.radians(d["elevation_tolerance_deg"]),
        snr_tolerance_db=float(d["snr_tolerance_db"]), rcs_tolerance_db=float(d["rcs_tolerance_db"]),
        min_detection_fraction=float(d["min_detection_fraction"]), required_range_m=opt("required_range_m"),
        coverage_tolerance_rad=math.radians(d["coverage_tolerance_deg"]), s11_max_db=float(d["s11_max_db"]),
        switch_tolerance_db=float(d["switch_tolerance_db"]), pair_threshold_db=float(d["pair_threshold_db"]))


def _fab(src: str, d: dict[str, Any]) -> FabSpec:
    vt = d["via_types"]
    bad = [v for v in vt if v not in VIA_TYPES]
    if bad or not vt or "through" not in vt:
        raise DesignError(src, "[fab] via_types", vt, 'a list of "through" (required: the probe vias) and "blind"')
    return FabSpec(board_house=d["board_house"], min_trace_m=d["min_trace_mm"] * 1e-3, min_space_m=d["min_space_mm"] * 1e-3,
                   min_drill_m=d["min_drill_mm"] * 1e-3, min_annular_ring_m=d["min_annular_ring_mm"] * 1e-3,
                   min_edge_clearance_m=d["min_edge_clearance_mm"] * 1e-3,
                   mask_expansion_m=d["mask_expansion_mm"] * 1e-3, via_types=tuple(dict.fromkeys(vt)))


def _switch(src: str, d: dict[str, Any], base_dir: Path) -> SwitchSpec:
    paths = {}
    for k in ("s2p_on", "s2p_off"):
        if k in d:
            p = Path(d[k])
            p = p if p.is_absolute() else (base_dir / p)
            try:
                found = p.is_file()
            except (OSError, ValueError):
                found = False
            if not found:
                raise DesignError(src, f"[switch] {k}", d[k], "an existing Touchstone (.s2p) file", problem="file not found")
            paths[k] = p
    if ("s2p_on" in paths) != ("s2p_off" in paths):
        raise DesignError(src, "[switch] s2p_on / s2p_off", "only one given", "both states, or neither (built-in data)")
    return SwitchSpec(part=d.get("part", "CE3520K3"), s2p_on=paths.get("s2p_on"), s2p_off=paths.get("s2p_off"))


def _oscillator(src: str, d: dict[str, Any]) -> OscillatorSpec:
    if d.get("temp_max_c", 70.0) < d.get("temp_min_c", 0.0):
        raise DesignError(src, "[oscillator] temp_max_c", d.get("temp_max_c"),
                          f">= [oscillator] temp_min_c = {d.get('temp_min_c', 0.0):g}")
    tol = d.get("resistor_tolerance_pct")
    cap = d.get("cell_capacity_mah")
    return OscillatorSpec(
        part=d.get("part", "LTC6906"), resistor_series=d.get("resistor_series", "E96"), supply_v=d.get("supply_v", 1.8),
        resistor_tolerance=None if tol is None else tol / 100.0,
        resistor_tcr_per_c=d.get("resistor_tcr_ppm_per_c", 100.0) * 1e-6,
        temp_min_c=d.get("temp_min_c", 0.0), temp_max_c=d.get("temp_max_c", 70.0),
        extra_tolerance=d.get("extra_tolerance_pct", 0.0) / 100.0, cell=d.get("cell", "CR2032"),
        cell_capacity_c=None if cap is None else cap * 3.6, load_capacitance_f=d.get("load_capacitance_pf", 0.0) * 1e-12,
        regulator_quiescent_a=d.get("regulator_quiescent_ua", 0.0) * 1e-6)


_INLINE_REQUIRED = ("f0_ghz", "bandwidth_mhz", "sample_rate_msps", "samples_per_chirp")


def _radar(src: str, d: dict[str, Any]) -> RadarProfile:
    if "profile" in d:
        try:
            base = get_profile(d["profile"])
        except FirmwareConfigError as exc:
            raise DesignError(src, "[radar] profile", d["profile"], str(exc).split("; allowed: ")[-1]) from None
    elif not d:
        base = get_profile("dragonfly-24ghz")
    else:
        missing = [k for k in _INLINE_REQUIRED if k not in d]
        if missing:
            raise DesignError(src, f"[radar] {missing[0]}", None,
                              "a value: give profile = \"NAME\" or all of " + ", ".join(_INLINE_REQUIRED), problem="missing")
        base = get_profile("dragonfly-24ghz").with_changes(name="inline", description=f"inline profile from {src}")
    ch: dict[str, Any] = {}
    if "f0_ghz" in d:
        ch["f0_hz"] = d["f0_ghz"] * 1e9
    if "bandwidth_mhz" in d:
        ch["bandwidth_hz"] = d["bandwidth_mhz"] * 1e6
    if "sample_rate_msps" in d:
        ch["sample_rate_hz"] = d["sample_rate_msps"] * 1e6
    if "samples_per_chirp" in d:
        ch["n_samples"] = d["samples_per_chirp"]
    for k in ("complex_sampling", "tx_power_dbm", "tx_gain_dbi", "rx_gain_dbi", "noise_figure_db",
              "min_received_power_dbm", "cross_polarized"):
        if k in d:
            ch[k] = d[k]
    prof = base.with_changes(**ch)
    n_s, fs = prof.n_samples, prof.sample_rate_hz
    period = d["chirp_period_ms"] * 1e-3 if "chirp_period_ms" in d else max(prof.chirp_period_s, n_s / fs)
    if period < n_s / fs * (1 - 1e-9):
        raise DesignError(src, "[radar] chirp_period_ms", d.get("chirp_period_ms"),
                          f">= the sampling time samples_per_chirp / sample_rate = {n_s / fs * 1e3:.4g} ms")
    ch2: dict[str, Any] = {"chirp_period_s": period}
    lam = C0 / prof.f0_hz
    if any(k in d for k in ("n_rx", "rx_spacing_wavelengths", "f0_ghz")):
        n_rx = d.get("n_rx", prof.n_rx)
        ch2["rx_positions_m"] = uniform_line(n_rx, d.get("rx_spacing_wavelengths", 0.5) * lam, axis=0)
    if any(k in d for k in ("n_tx", "tx_spacing_wavelengths", "f0_ghz")):
        n_tx = d.get("n_tx", prof.n_tx)
        ch2["tx_positions_m"] = uniform_line(n_tx, d.get("tx_spacing_wavelengths", 2.0) * lam, axis=2,
                                             offset_m=(-2.0 * lam, 0.0, 0.0))
    n_tx = len(ch2.get("tx_positions_m", prof.tx_positions_m))
    if "tx_schedule" in d:
        sched = d["tx_schedule"]
        if not sched or not all(isinstance(t, int) and not isinstance(t, bool) and -1 <= t < n_tx for t in sched):
            raise DesignError(src, "[radar] tx_schedule", sched, f"a non-empty list of integers from -1 (idle) to {n_tx - 1}")
        ch2["tx_schedule"] = tuple(sched)
    elif n_tx != prof.n_tx:
        ch2["tx_schedule"] = tuple(x for k in range(n_tx) for x in (k, -1))
    if not any(t >= 0 for t in ch2.get("tx_schedule", prof.tx_schedule)):
        raise DesignError(src, "[radar] tx_schedule", d.get("tx_schedule"), "at least one active Tx slot")
    return prof.with_changes(**ch2)


def fov_candidate_count(array: ArraySpec, board: BoardSpec) -> int:
    """Lattice points a ``field_of_view_deg`` grid ray-traces: those within the board's half-size of the axis."""
    r = 0.5 * min(board.width_m, board.height_m) - 0.5 * array.pitch_m
    if r <= 0:
        return 1
    m = r / array.pitch_m
    return int(math.pi * m * m + 4 * m + 1)


def _check_sizes(src: str, array: ArraySpec, board: BoardSpec) -> None:
    """Bound what the grid will trace and hold before anything is allocated (see :data:`MAX_FOV_CANDIDATES`)."""
    if array.field_of_view_rad is not None:
        n = fov_candidate_count(array, board)
        if n > MAX_FOV_CANDIDATES:
            lo, hi = array.pitch_m, 0.5 * min(board.width_m, board.height_m)
            for _ in range(60):   # the smallest pitch within the bound (the count falls with the pitch)
                mid = 0.5 * (lo + hi)
                lo, hi = (mid, hi) if fov_candidate_count(ArraySpec(pitch_m=mid), board) > MAX_FOV_CANDIDATES else (lo, mid)
            need = math.ceil(hi * 1e5) / 100   # mm, rounded up to 0.01 mm
            raise DesignError(src, "[array] pitch_mm", array.pitch_m * 1e3,
                              f">= {need:.3g} mm on this {board.width_m * 1e3:g} x {board.height_m * 1e3:g} mm board "
                              f"(a field_of_view_deg grid ray-traces every lattice point on the board: at most "
                              f"{MAX_FOV_CANDIDATES}), or give pixel_count (at most {MAX_PIXELS})",
                              problem=f"the grid would trace {n} candidate pixels")


def _check_radar_sees_tag(src: str, tag: TagSpec, radar: RadarProfile) -> None:
    lo, hi = radar.f0_hz, radar.f0_hz + radar.bandwidth_hz
    if not (lo * 0.9 <= tag.frequency_hz <= hi * 1.1):
        raise DesignError(src, "[tag] frequency_ghz", tag.frequency_hz / 1e9,
                          f"within 10 % of the radar's {lo / 1e9:g}-{hi / 1e9:g} GHz sweep ([radar] {radar.name})",
                          problem="the radar cannot see this tag")
    if not (lo <= tag.frequency_hz <= hi):
        warnings.warn(f"{src}: [tag] frequency_ghz = {tag.frequency_hz / 1e9:g} lies outside the radar's "
                      f"{lo / 1e9:g}-{hi / 1e9:g} GHz sweep; the tag is detuned during the chirp. "
                      "Set it to the sweep centre.", DesignWarning, stacklevel=3)
    nyq = radar.if_bandwidth_hz
    if tag.f_mod_hz >= nyq:
        raise DesignError(src, "[tag] f_mod_khz", tag.f_mod_hz / 1e3,
                          f"< {nyq / 1e3:g} kHz, the IF bandwidth (f_S/2) of radar {radar.name}",
                          problem="the radar cannot see this modulation")
    f_b10 = float(radar.beat_frequency_hz(10.0))
    if tag.f_mod_hz + f_b10 >= nyq or tag.f_mod_hz - f_b10 <= 0:
        warnings.warn(f"{src}: [tag] f_mod_khz = {tag.f_mod_hz / 1e3:g}: a sideband of a tag at 10 m "
                      f"(beat {f_b10 / 1e3:.1f} kHz) falls outside 0-{nyq / 1e3:g} kHz. "
                      "Move f_mod towards the middle of the IF band.", DesignWarning, stacklevel=3)

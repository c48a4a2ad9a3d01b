"""The design file's schema: every key, its type, unit and allowed range, and the resource bounds.

Split from :mod:`tagdesign.design` (which validates a file against it and re-exports these names).
Units live in the key names (``focal_length_mm``); the bounds are in the key's own (file) unit.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from lens.equations import RADIUS_RULES

SCHEMA_VERSION = 1

# Resource bounds: a design file is untrusted, so every size it implies is bounded before anything is allocated.
MAX_DESIGN_BYTES = 1 << 20
"""Largest design file read (bytes): 1 MiB (the built-in design is about 10 kB)."""
MAX_STRING_CHARS = 256
"""Longest string value (names, materials); Touchstone paths may have up to 4096 characters."""
MAX_PIXELS = 121
"""Most pixels a design may have (an 11 x 11 grid; the paper's tag has 29). The build's array step grows faster
than linearly with the count (its half-pitch check models about 4x the pixels): measured on 2 shared cores,
29 pixels take 41 s and 0.84 GB, 121 pixels 2-9 min and 1.3 GB."""
MAX_FOV_CANDIDATES = 500
"""Most lattice points a ``field_of_view_deg`` grid may ray-trace to pick its pixels (about pi (r / pitch)^2 for
the board's half-size r). Each candidate's trace holds about 2 MB (measured: 1029 candidates peak at 2.2 GB), so
this bounds the trace near 1 GB; the built-in board at the paper's 7.35 mm pitch has about 55."""
MIN_FEATURE_MM = 0.01
"""Smallest CAD feature (mm): lens and rim thickness, board layers, pitch, outline. The STL tessellation
tolerance is 0.01 mm and OpenCascade's is 1e-7 mm; thinner non-zero features fail or vanish in the CAD kernel."""
MAX_TX_SLOTS = 1024
"""Longest ``[radar] tx_schedule`` (slots)."""


# --------------------------------------------------------------------------------------------
# Schema
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Key:
    """One design-file key: its type, whether it is required, and its allowed range.

    ``gt``/``ge``/``lt``/``le`` are bounds in the key's own (file) unit.
    """

    type: type | tuple[type, ...]
    required: bool = False
    default: Any = None
    gt: float | None = None
    ge: float | None = None
    lt: float | None = None
    le: float | None = None
    choices: tuple[str, ...] | None = None
    doc: str = ""


NUM = (int, float)

SCHEMA: dict[str, dict[str, Key]] = {
    "": {
        "schema_version": Key(int, default=SCHEMA_VERSION, ge=1, le=SCHEMA_VERSION, doc="design file version"),
        "name": Key(str, default="tag", doc="design name used in reports"),
    },
    "tag": {
        "frequency_ghz": Key(NUM, required=True, gt=0.0, le=300.0, doc="operating carrier frequency (GHz)"),
        "f_mod_khz": Key(NUM, required=True, gt=0.0, doc="modulation frequency (kHz)"),
    },
    "lens": {
        "material": Key(str, required=True, doc="lens dielectric"),
        "focal_length_mm": Key(NUM, required=True, gt=0.0, le=2000.0,
                               doc="design focal length F (mm); its meaning is set by radius_from"),
        "radius_from": Key(str, default="eq13", choices=RADIUS_RULES,
                           doc="rule for the surface radius R: eq13 = thin lens R = 2F(sqrt(eps_r)-1); "
                           "back_focal_distance = thick lens focusing F behind its back vertex; "
                           "effective_focal_length = thick lens whose EFL is F"),
        "aperture_mm": Key(NUM, required=True, gt=0.0, le=2000.0, doc="clear aperture (lens) diameter D (mm)"),
        "edge_thickness_mm": Key(NUM, ge=0.0, le=100.0,
                                 doc="thickness at the aperture edge and of the rim (mm): 0 (knife edge) or "
                                 f">= {MIN_FEATURE_MM:g}; default 1"),
        "center_thickness_mm": Key(NUM, ge=MIN_FEATURE_MM, le=2000.0,
                                   doc="centre thickness (mm), instead of edge_thickness_mm"),
        "rim_mm": Key(NUM, default=0.0, ge=0.0, le=100.0,
                      doc=f"flat clamping rim width outside D (mm): 0 or >= {MIN_FEATURE_MM:g}"),
        "eps_r": Key(NUM, ge=1.0, le=100.0, doc="relative permittivity of a custom material"),
        "loss_tangent": Key(NUM, ge=0.0, le=1.0, doc="loss tangent of a custom material"),
        "density_g_cm3": Key(NUM, gt=0.0, le=25.0, doc="density of a custom material (g/cm³)"),
        "beam_pull_per_rad2": Key(NUM, ge=0.0, le=2.0,
                                  doc="measured full-wave correction of the ray-traced beam directions: each "
                                  "pixel's beam moves a·θ³ towards the axis (θ its off-axis angle, rad; a in "
                                  "rad⁻²); default 0.22, measured with Meep on the default lens "
                                  "(docs/fullwave.md); 0 = the ray trace alone; `tagdesign fullwave` fits "
                                  "it for your lens"),
    },
    "array": {
        "pitch_mm": Key(NUM, required=True, ge=MIN_FEATURE_MM, le=2000.0, doc="grid pitch (mm)"),
        "pixel_count": Key(int, ge=1, le=MAX_PIXELS, doc=f"number of pixels (at most {MAX_PIXELS})"),
        "field_of_view_deg": Key(NUM, gt=0.0, lt=180.0, doc="target full field of view (deg)"),
        "distance_mm": Key(NUM, gt=0.0, le=2000.0,
                           doc="patch-plane distance behind the lens's back vertex (mm); default: the back focal distance"),
    },
    "board": {
        "substrate": Key(str, default="RO4350B", doc="PCB laminate"),
        "thickness_mm": Key(NUM, required=True, ge=MIN_FEATURE_MM, le=10.0, doc="dielectric thickness (mm)"),
        "bottom_dielectric_mm": Key(NUM, default=0.254, ge=MIN_FEATURE_MM, le=10.0,
                                    doc="dielectric between the ground plane and the bottom (switch) layer (mm)"),
        "width_mm": Key(NUM, ge=1.0, le=2000.0, doc="board outline width (mm)"),
        "height_mm": Key(NUM, ge=1.0, le=2000.0, doc="board outline height (mm)"),
        "eps_r": Key(NUM, ge=1.0, le=100.0, doc="relative permittivity of a custom substrate"),
        "loss_tangent": Key(NUM, ge=0.0, le=1.0, doc="loss tangent of a custom substrate"),
    },
    "switch": {
        "part": Key(str, default="CE3520K3", choices=("CE3520K3",), doc="switch transistor"),
        "s2p_on": Key(str, doc="measured Touchstone file of the ON state"),
        "s2p_off": Key(str, doc="measured Touchstone file of the OFF state"),
    },
    "oscillator": {
        "part": Key(str, default="LTC6906", choices=("LTC6906",), doc="oscillator"),
        "resistor_series": Key(str, default="E96", choices=("E24", "E48", "E96", "E192"), doc="R_SET series"),
        "supply_v": Key(NUM, default=1.8, ge=1.0, le=5.5, doc="oscillator supply (V)"),
        "resistor_tolerance_pct": Key(NUM, gt=0.0, le=20.0, doc="R_SET tolerance (%); default: the series' own"),
        "resistor_tcr_ppm_per_c": Key(NUM, default=100.0, ge=0.0, le=2000.0, doc="R_SET temperature coefficient (ppm/°C)"),
        "temp_min_c": Key(NUM, default=0.0, ge=-60.0, le=150.0, doc="lowest operating temperature (°C)"),
        "temp_max_c": Key(NUM, default=70.0, ge=-60.0, le=150.0, doc="highest operating temperature (°C)"),
        "extra_tolerance_pct": Key(NUM, default=0.0, ge=0.0, le=20.0, doc="extra frequency margin (%)"),
        "cell": Key(str, default="CR2032", choices=("CR2032", "CR2450", "LIR2032", "AA"), doc="battery cell"),
        "cell_capacity_mah": Key(NUM, gt=0.0, le=1e6, doc="cell capacity (mAh); default: the cell's nominal"),
        "load_capacitance_pf": Key(NUM, default=0.0, ge=0.0, le=1e5, doc="capacitance the oscillator drives (pF)"),
        "regulator_quiescent_ua": Key(NUM, default=0.0, ge=0.0, le=1e4, doc="regulator quiescent current (µA)"),
    },
    "radar": {
        "profile": Key(str, doc="built-in radar profile name"),
        "f0_ghz": Key(NUM, gt=0.0, le=300.0, doc="chirp start frequency (GHz)"),
        "bandwidth_mhz": Key(NUM, gt=0.0, le=20000.0, doc="swept bandwidth (MHz)"),
        "sample_rate_msps": Key(NUM, gt=0.0, le=1000.0, doc="ADC sample rate (Msps)"),
        "samples_per_chirp": Key(int, ge=8, le=1 << 20, doc="ADC samples per chirp"),
        "chirp_period_ms": Key(NUM, gt=0.0, le=1000.0, doc="chirp start-to-start time (ms)"),
        "complex_sampling": Key(bool, doc="I/Q (true) or real I channel (false)"),
        "n_rx": Key(int, ge=1, le=64, doc="receive antennas along x"),
        "rx_spacing_wavelengths": Key(NUM, gt=0.0, le=100.0, doc="Rx spacing (λ)"),
        "n_tx": Key(int, ge=1, le=16, doc="transmit antennas along z"),
        "tx_spacing_wavelengths": Key(NUM, gt=0.0, le=100.0, doc="Tx spacing (λ)"),
        "tx_schedule": Key(list, doc=f"Tx index per chirp slot, -1 for idle (at most {MAX_TX_SLOTS} slots)"),
        "tx_power_dbm": Key(NUM, ge=-50.0, le=60.0, doc="transmit power (dBm)"),
        "tx_gain_dbi": Key(NUM, ge=-20.0, le=60.0, doc="Tx antenna gain (dBi)"),
        "rx_gain_dbi": Key(NUM, ge=-20.0, le=60.0, doc="Rx antenna gain (dBi)"),
        "noise_figure_db": Key(NUM, ge=0.0, le=50.0, doc="receiver noise figure (dB)"),
        "min_received_power_dbm": Key(NUM, ge=-250.0, le=0.0, doc="minimum detectable power (dBm)"),
        "cross_polarized": Key(bool, doc="Tx and Rx orthogonally polarized"),
    },
    "link": {
        "lens_loss_db": Key(NUM, ge=-60.0, le=0.0, doc="override: round-trip lens dielectric loss (dB)"),
        "lens_reflection_db": Key(NUM, ge=-60.0, le=0.0, doc="override: round-trip lens surface reflections (dB)"),
        "patch_efficiency_db": Key(NUM, ge=-60.0, le=0.0, doc="override: round-trip patch radiation efficiency (dB)"),
        "cross_pol_conversion_db": Key(NUM, ge=-60.0, le=0.0, doc="override: cross-polarization conversion (dB)"),
        "modulation_efficiency_db": Key(NUM, ge=-60.0, le=0.0, doc="override: switch modulation efficiency (dB)"),
        "square_wave_fundamental_db": Key(NUM, ge=-60.0, le=0.0, doc="override: power in one f_m sideband (dB)"),
        "duty_cycle": Key(NUM, default=0.5, gt=0.0, lt=1.0, doc="switch drive duty cycle"),
        "patch_xpd_db": Key(NUM, default=20.0, gt=0.0, le=60.0, doc="patch cross-polar discrimination (dB)"),
        "window": Key(str, default="hann", choices=("hann", "hamming", "blackman", "rectangular"), doc="range-FFT window"),
        "false_alarm_probability": Key(NUM, default=1e-6, gt=0.0, lt=0.5, doc="false-alarm probability per range cell"),
        "detection_probability": Key(NUM, default=0.9, gt=0.0, lt=1.0, doc="detection probability for the range"),
        "detection_snr_db": Key(NUM, ge=-20.0, le=60.0, doc="override: required per-bin SNR (dB)"),
        "min_power_from": Key(str, default="auto", choices=("auto", "profile", "receiver"),
                              doc="P_r,min for the range: radar's stated value, receiver model, or auto"),
    },
    "verify": {
        "f_mod_tolerance_pct": Key(NUM, gt=0.0, le=50.0,
                                   doc="f_m window half-width around the planned resistor's nominal (%); "
                                   "default: the LTC6906 worst-case window of [oscillator]"),
        "range_tolerance_m": Key(NUM, default=0.10, gt=0.0, le=100.0, doc="allowed |median range - bench distance| (m)"),
        "azimuth_tolerance_deg": Key(NUM, default=2.0, gt=0.0, le=90.0, doc="allowed |median azimuth - bench| (deg)"),
        "elevation_tolerance_deg": Key(NUM, default=3.0, gt=0.0, le=90.0, doc="allowed |median elevation - bench| (deg)"),
        "snr_tolerance_db": Key(NUM, default=3.0, gt=0.0, le=60.0, doc="SNR may fall this far below the prediction (dB)"),
        "rcs_tolerance_db": Key(NUM, default=2.0, gt=0.0, le=60.0, doc="allowed |measured - predicted RCS| (dB)"),
        "min_detection_fraction": Key(NUM, default=0.95, gt=0.0, le=1.0, doc="fraction of chirps the tag must be detected on"),
        "required_range_m": Key(NUM, gt=0.0, le=1e5, doc="maximum range the tag must reach (m); default: report only"),
        "coverage_tolerance_deg": Key(NUM, default=15.0, gt=0.0, le=180.0,
                                      doc="allowed |measured - predicted coverage angle|, turntable (deg)"),
        "s11_max_db": Key(NUM, default=-10.0, ge=-60.0, le=0.0, doc="patch |S11| at the carrier must be below (dB)"),
        "switch_tolerance_db": Key(NUM, default=3.0, gt=0.0, le=60.0,
                                   doc="switch modulation efficiency may fall this far below the model (dB)"),
        "pair_threshold_db": Key(NUM, default=8.0, ge=3.0, le=60.0,
                                 doc="f_m +- f_b pair search threshold above the noise floor (dB)"),
    },
    "fab": {
        "board_house": Key(str, default="generic advanced RF (controlled-depth blind vias)",
                           doc="name of the board house's rule set"),
        "min_trace_mm": Key(NUM, default=0.1, gt=0.0, le=2.0, doc="minimum track width (mm)"),
        "min_space_mm": Key(NUM, default=0.1, gt=0.0, le=2.0, doc="minimum copper-to-copper spacing (mm)"),
        "min_drill_mm": Key(NUM, default=0.15, gt=0.0, le=5.0, doc="smallest drill (mm)"),
        "min_annular_ring_mm": Key(NUM, default=0.1, ge=0.0, le=2.0, doc="minimum annular ring (pad - drill)/2 (mm)"),
        "min_edge_clearance_mm": Key(NUM, default=0.3, ge=0.0, le=10.0, doc="copper to board edge (mm)"),
        "mask_expansion_mm": Key(NUM, default=0.05, ge=0.0, le=1.0, doc="solder-mask opening beyond each pad (mm)"),
        "via_types": Key(list, default=["through", "blind"], doc="via spans the house makes: \"through\", \"blind\""),
    },
}
"""Every key a design file may hold, by section ("" is the top level)."""

VIA_TYPES = ("through", "blind")
"""Via spans a ``[fab] via_types`` list may name."""

REQUIRED_SECTIONS = ("tag", "lens", "array", "board")

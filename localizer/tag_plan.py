"""The tags of a frequency plan as the pipeline takes them (:class:`TagChannel`, :func:`parse_tags`).

Both names are part of :mod:`localizer.pipeline`'s public contract and importable from there.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

from .errors import LocalizerError


@dataclass(frozen=True)
class TagChannel:
    """One tag of the frequency plan.

    Attributes
    ----------
    id : str
        Tag identity.
    f_mod_hz : float
        Nominal modulation (square-wave) frequency f_m (Hz).
    window_hz : float, (lo, hi) or None
        A number: half-width of the tag's search window around f_m (Hz). A pair (the
        ``firmware_config`` plan's ``window_hz``): the oscillator's worst-case f_m range (Hz); the
        search window is then that range widened by the beat frequency at
        ``PipelineConfig.max_range_m``. None: f_m within ``PipelineConfig.fmod_tolerance``; the
        window is limited to half the distance to the nearest other tag.
    band_hz : (lo, hi) or None
        The plan's IF band where the tag's two peaks can appear (Hz); used as the search window.
    """

    id: str
    f_mod_hz: float
    window_hz: float | tuple[float, float] | None = None
    band_hz: tuple[float, float] | None = None


def parse_tags(tags: Any) -> list[TagChannel]:
    """TagChannels from a list of TagChannel/dicts or a plan dict ``{"tags": [...]}``.

    Raises
    ------
    LocalizerError
        Naming the entry and field that is missing or invalid.
    """
    if isinstance(tags, Mapping):
        if "tags" not in tags:
            raise LocalizerError(f"frequency plan has no 'tags' list (keys: {', '.join(map(str, tags))}); "
                                 "expected {'tags': [{'id': ..., 'f_mod_hz': ...}, ...]}")
        tags = tags["tags"]
    out: list[TagChannel] = []
    for i, t in enumerate(tags or []):
        if isinstance(t, TagChannel):
            out.append(t)
            continue
        if not isinstance(t, Mapping):
            raise LocalizerError(f"tags[{i}] = {t!r}; allowed: TagChannel or dict with 'id' and 'f_mod_hz'")
        if "id" not in t or "f_mod_hz" not in t:
            raise LocalizerError(f"tags[{i}] = {dict(t)!r} lacks 'id' or 'f_mod_hz' (Hz)")
        try:
            f = float(t["f_mod_hz"])
            w = t.get("window_hz")
            if w is not None:
                w = tuple(float(v) for v in w) if isinstance(w, (list, tuple)) else float(w)
                if isinstance(w, tuple) and (len(w) != 2 or not w[0] <= f <= w[1]):
                    raise ValueError
            b = t.get("band_hz")
            if b is not None:
                b = tuple(float(v) for v in b)
                if len(b) != 2 or not b[0] < b[1]:
                    raise ValueError
        except (TypeError, ValueError):
            raise LocalizerError(f"tags[{i}]: f_mod_hz = {t.get('f_mod_hz')!r}, window_hz = {t.get('window_hz')!r}, "
                                 f"band_hz = {t.get('band_hz')!r}; allowed: numbers (Hz), window_hz a half-width or "
                                 "[lo, hi] around f_mod_hz, band_hz [lo, hi]") from None
        out.append(TagChannel(id=str(t["id"]), f_mod_hz=f, window_hz=w, band_hz=b))
    if not out:
        raise LocalizerError("no tags to track; give a plan with at least one {'id', 'f_mod_hz'} entry")
    ids = [t.id for t in out]
    if len(set(ids)) != len(ids):
        raise LocalizerError(f"tag ids {ids} are not unique; allowed: one entry per tag id")
    return out

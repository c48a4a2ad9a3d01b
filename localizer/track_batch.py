"""The tracking half of a block of chirps on the compiled kernels of :mod:`localizer.track_kernels`.

:meth:`localizer.pipeline.Localizer.process_block` hands a block's peak pairs to :func:`track_block`
(blocks of at least 8 chirps; one chirp at a time, the live path, stays on the Python reference).
It does what the reference loop does -- per (chirp, tag) the layout corrections and
:meth:`ElevationTracker.update`, then :meth:`Localizer._make_fixes` -- in three kernel calls per
block plus one per tag, with the trackers' state packed into arrays on the way in and written back
on the way out, so that the Python objects (``Localizer.trackers``, ``Localizer.tag_array``) hold
the same state as after the reference loop. Python takes over for the rare chirps the kernels
leave to it: a tracker still collecting its start-up chirps (:meth:`ElevationTracker._initialise`),
a gap, a running-bias alarm (:meth:`ElevationTracker._running_branch_is_best`) and a restart.

The fixes come out in the reference's order (time, chirp, then the order in which the trackers
released them); ``tests/test_pipeline_equality.py`` and ``tests/test_track_kernels.py`` check
that they equal the reference's.

References
----------
DragonFly paper, section 3 (Figure 4); issue 16 item 6 (docs/localizer.md "Speed").
"""

from __future__ import annotations

import math
from operator import attrgetter
from typing import Any

import numpy as np

from . import track_kernels as K
from .array_geometry import rx_u_variance_weight
from .pipeline import Fix, PendingMeasurement

_OUT_FIELDS = attrgetter("index", "sin_elevation", "radial_velocity_mps", "range_m", "exception", "range_chirp_m",
                         "sigma_sin_elevation")  # of an ElevationOutput
_SHIFT = 24  # emission order key: ((block row * n_tags + tag) << _SHIFT) + position in the released list


def _geometry_arrays(loc) -> tuple:
    """Per-Localizer constant arrays of the kernels (cached on the Localizer)."""
    g = getattr(loc, "_kernel_geometry", None)
    if g is None:
        geo = loc.array
        n_tx = geo.n_tx
        tx_geo = np.zeros((n_tx, 7))
        for k in range(n_tx):
            t, tc = geo.tx_m[k], geo.tx_column_m(k)
            tx_geo[k, :3], tx_geo[k, 3:6] = t, tc
            tx_geo[k, 6] = 0.0 if (abs(t[0] - tc[0]) < 1e-12 and abs(t[1] - tc[1]) < 1e-12) else 1.0
        g = dict(tx_geo=tx_geo, centroid=np.asarray(geo.rx_centroid_m, float).copy(),
                 mid=np.asarray(loc.geom.tx_mid_m, float).copy(), role=np.asarray(geo.tx_role, np.int64),
                 tx_x=np.asarray(geo.tx_m[:, 0], float).copy(), wr=rx_u_variance_weight(geo),
                 ax0=float(geo.rx_axis[0]), ax2=float(geo.rx_axis[2]))
        loc._kernel_geometry = g
    return g


def track_block(loc, pk: Any, t_s: np.ndarray, tx_index: np.ndarray, idx_all: np.ndarray, base: int,
                truth_m: np.ndarray | None) -> list[Fix]:
    """The fixes of one block after its peak pairs ``pk`` (what the reference loop of ``process_block`` returns).

    Parameters
    ----------
    loc : localizer.pipeline.Localizer
    pk : PeakPairs
        The block's active chirps' pairs (``Localizer._measure``).
    t_s, tx_index : ndarray, shape (B,)
        Chirp start times (s) and Tx of the whole block.
    idx_all : ndarray of int
        Active chirps of the block.
    base : int
        Chirp index of the block's first chirp.
    truth_m : ndarray, shape (B, n_tags, 3), optional
        Ground truth.

    Returns
    -------
    list of Fix
    """
    g = _geometry_arrays(loc)
    det, u_a, snr_a, sr_a, su_a, bad_a, r_a, fm_a, th_a = (np.asarray(a) for a in loc._pair_arrays(pk))
    f64 = np.float64
    det = np.ascontiguousarray(det, bool)  # C-contiguous float64/bool: one specialization of each kernel
    u_a, snr_a, sr_a, su_a, r_a, fm_a = (np.ascontiguousarray(a, f64) for a in (u_a, snr_a, sr_a, su_a, r_a, fm_a))
    nb, nt = det.shape
    t_act = t_s[idx_all]
    tx_act = tx_index[idx_all].astype(np.int64)
    n_cal = len(loc.tx_cal_phase_l)
    tcal = np.where(tx_act < n_cal, loc.tx_cal_phase[np.minimum(tx_act, n_cal - 1)], 0.0)
    theta = np.asarray(th_a, f64) - tcal[:, None]
    n_role = len(loc.tx_role_l)
    role = np.where(tx_act < n_role, g["role"][np.minimum(tx_act, n_role - 1)], 0)
    if not loc.d_tx:
        role = np.where(role != 0, -1, role)  # an upper Tx whose schedule gives no elevation: not used
    t_mid = t_act + 0.5 * (loc.n - 1) / loc.fs
    trackers, states = loc.trackers, loc.tag_array
    f_est = np.array([tr.f_mod_hz for tr in trackers], f64)
    n_det = np.array([tr.n_detections for tr in trackers], f64)
    st_u = np.array([0.0 if st.u is None else st.u for st in states], f64)
    st_has = np.array([st.u is not None for st in states])
    st_w = np.array([st.w for st in states], f64)
    gain = np.array([st.gain for st in states], f64)
    first = np.array([tr.n_fixes == 0 for tr in trackers])
    kind = np.where(np.asarray(bad_a, bool), 2, 1).astype(np.int8)
    theta_t = np.zeros((nb, nt))
    K.prepare_block(det, u_a, r_a, theta, fm_a, role, tx_act, g["tx_geo"], g["centroid"], loc.wavelength,
                    g["ax0"], g["ax2"], float(loc.d_tx), f_est, n_det, st_u, st_has, st_w, first, gain, theta_t, kind)
    for ti, tr in enumerate(trackers):
        tr.f_mod_hz, tr.n_detections = float(f_est[ti]), int(n_det[ti])
        if st_has[ti]:
            states[ti].u = float(st_u[ti])
    loc.n_imbalanced += int(np.count_nonzero(kind == 2))

    # the elevation trackers, tag by tag (their states are independent)
    k_rows: list[tuple] = []  # per tag: (ti, block rows, kernel outputs (K, 6))
    py_rows: list[tuple] = []  # (emit, ti, ElevationOutput)
    for ti, tr in enumerate(trackers):
        ks = np.nonzero(kind[:, ti])[0]
        if not ks.size:
            continue
        meas = kind[ks, ti] == 1
        keys = np.where(meas, base + idx_all[ks], -1)

        lists: list = []

        def before(k0: int, k1: int, ti: int = ti, tr: Any = tr, ks: np.ndarray = ks, keys: np.ndarray = keys,
                   lists: list = lists) -> None:
            # the Python reference takes chirps k0..k1-1: their measurements wait in pending, as in the reference loop
            if not lists:  # this tag's columns as Python floats, once per block
                lists.append(keys.tolist())
                lists.extend(a[ks].tolist() for a in (t_act, tx_act))
                lists.extend(a[ks, ti].tolist() for a in (u_a, snr_a, fm_a))
                lists.append(list(map(tuple, truth_m[idx_all[ks], ti].tolist())) if truth_m is not None
                             else [(math.nan, math.nan, math.nan)] * ks.size)
                lists.extend(a[ks, ti].tolist() for a in (theta, sr_a, su_a))
            pend = tr.pending
            for key, t_, tx_, u_, sn_, fm_, tru_, th_, sr_, su_ in zip(*(c[k0:k1] for c in lists)):
                if key >= 0:
                    pend[key] = PendingMeasurement(t_, tx_, u_, sn_, fm_, tru_, th_, ti, sr_, su_)

        out, valid, py = update_stream(tr.elevation, t_mid[ks], role[ks], np.where(meas, theta_t[ks, ti], np.nan),
                                       r_a[ks, ti], snr_a[ks, ti], keys, before)
        for k, outs in py:
            # a disturbed pair's slot makes no fix of its own, but may release earlier chirps' (start-up, gap)
            emit = (int(ks[k]) * nt + ti) << _SHIFT
            py_rows.extend((emit + j, ti, o) for j, o in enumerate(outs) if o.index >= 0)
        if valid.any():
            k_rows.append((ti, ks[valid], out[valid]))
    return _fixes(loc, g, k_rows, py_rows, nt, t_act, tx_act, u_a, snr_a, fm_a, theta, sr_a, su_a, truth_m, idx_all,
                  base)


def update_stream(trk, t: np.ndarray, role: np.ndarray, theta: np.ndarray, r_meas: np.ndarray, snr_db: np.ndarray,
                  index: np.ndarray, before: Any = None) -> tuple[np.ndarray, np.ndarray, list]:
    """:meth:`ElevationTracker.update` for a stream of chirps, compiled wherever the tracker is in its steady state.

    Parameters
    ----------
    trk : ElevationTracker
        Updated in place (its state afterwards is the reference's).
    t, role, theta, r_meas, snr_db, index : ndarray, shape (K,)
        The arguments of each ``update`` call (theta NaN for a rejected chirp).
    before : callable(k0, k1), optional
        Called before the Python reference takes chirps k0..k1-1.

    Returns
    -------
    out : ndarray, shape (K, 6)
        Where ``valid``: the kernel's output of chirp k (sin elevation, velocity, range, exception,
        range of the chirp, sigma of sin elevation; index ``index[k]``).
    valid : ndarray of bool, shape (K,)
    py : list of (k, list of ElevationOutput)
        What the Python reference's ``update`` returned for the chirps it took, in order.
    """
    n_k = t.size
    t = np.ascontiguousarray(t, np.float64)  # one specialization of the kernel
    role = np.ascontiguousarray(role, np.int64)
    theta, r_meas, snr_db = (np.ascontiguousarray(a, np.float64) for a in (theta, r_meas, snr_db))
    out = np.empty((n_k, 6))
    valid = np.zeros(n_k, dtype=bool)
    py: list = []
    s = np.empty(K.N_STATE)
    hist = np.empty(K.N_HIST)
    k, packed, seg0 = 0, False, 0
    while k < n_k:
        if trk.initialized:
            if not packed:
                K.pack_tracker(trk, s, hist)
                c = K.tracker_params(trk)
                packed, seg0 = True, k
            k = K.run_elevation(s, hist, c, t, role, theta, r_meas, snr_db, k, out, valid)
            if k >= n_k:
                break
            _unpack(trk, s, hist, t, r_meas, out, valid, seg0, k)
            packed = False
        else:
            # collecting start-up chirps: append those that neither end a gap nor complete the buffer, as
            # update() would (the chirp that completes it, or follows a gap, takes the reference below)
            j = _buffer_run(trk, t, k)
            if j > k:
                if before is not None:
                    before(k, j)
                trk.buffer.extend(zip(t[k:j].tolist(), role[k:j].tolist(), theta[k:j].tolist(), r_meas[k:j].tolist(),
                                      snr_db[k:j].tolist(), np.asarray(index[k:j]).tolist()))
                trk.last_t = float(t[j - 1])
                k = j
                continue
        # the Python reference for this chirp (start-up, gap, bias alarm, restart)
        if before is not None:
            before(k, k + 1)
        py.append((k, trk.update(float(t[k]), int(role[k]), float(theta[k]), float(r_meas[k]), float(snr_db[k]),
                                 int(index[k]))))
        k += 1
    if packed:
        _unpack(trk, s, hist, t, r_meas, out, valid, seg0, n_k)
    return out, valid, py


def _buffer_run(trk, t: np.ndarray, k: int) -> int:
    """End of the run of chirps from k that an uninitialised tracker would only buffer (no gap, buffer not full)."""
    room = max(6, trk.config.init_chirps) - len(trk.buffer) - 1
    last, gap = trk.last_t, trk.config.max_gap_s
    j, n = k, min(t.size, k + max(room, 0))
    tl = t[k:n].tolist()
    for tj in tl:
        if last is not None and not (0.0 <= tj - last <= gap):
            break
        last = tj
        j += 1
    return j


def _unpack(trk, s: np.ndarray, hist: np.ndarray, tt: np.ndarray, rr: np.ndarray, out: np.ndarray,
            valid: np.ndarray, k0: int, k1: int) -> None:
    """State back into the tracker, and the chirps the kernel tracked in [k0, k1) into its recent history."""
    K.unpack_tracker(trk, s, hist)
    v = valid[k0:k1]
    if v.any():
        trk.recent.extend(zip(tt[k0:k1][v].tolist(), rr[k0:k1][v].tolist(), out[k0:k1, 1][v].tolist()))


def _fixes(loc, g: dict, k_rows: list, py_rows: list, nt: int, t_act, tx_act, u_a, snr_a, fm_a, theta, sr_a, su_a,
           truth_m, idx_all, base: int) -> list[Fix]:
    """:meth:`Localizer._make_fixes` for the kernels' and Python's tracker outputs of a block."""
    cols: dict[str, list] = {k: [] for k in ("emit", "tag", "t", "tx", "u", "th", "snr", "fm", "tru", "sr", "su",
                                             "idx", "se", "v", "rng", "exc", "rch", "sse")}
    for ti, bis, out in k_rows:
        cols["emit"].append((bis * nt + ti) << _SHIFT)
        cols["tag"].append(np.full(bis.size, ti))
        for name, a in (("t", t_act), ("tx", tx_act)):
            cols[name].append(a[bis])
        for name, a in (("u", u_a), ("th", theta), ("snr", snr_a), ("fm", fm_a), ("sr", sr_a), ("su", su_a)):
            cols[name].append(a[bis, ti])
        b = idx_all[bis]
        cols["tru"].append(truth_m[b, ti] if truth_m is not None else np.full((bis.size, 3), np.nan))
        cols["idx"].append(base + b)
        for j, name in enumerate(("se", "v", "rng", "exc", "rch", "sse")):
            cols[name].append(out[:, j])
    if py_rows:
        trackers = loc.trackers
        ps = [(e, ti, o, trackers[ti].pending.pop(o.index)) for e, ti, o in py_rows]
        cols["emit"].append(np.array([e for e, _, _, _ in ps], np.int64))
        cols["tag"].append(np.array([ti for _, ti, _, _ in ps], np.int64))
        pm = list(zip(*[p for *_, p in ps]))  # PendingMeasurement columns
        for name, f in (("t", "t_s"), ("tx", "tx"), ("u", "u_axis"), ("th", "theta"), ("snr", "snr_db"),
                        ("fm", "f_mod_hz"), ("sr", "sigma_range_m"), ("su", "sigma_u")):
            cols[name].append(np.array(pm[PendingMeasurement._fields.index(f)]))
        cols["tru"].append(np.array(pm[PendingMeasurement._fields.index("truth_m")], float).reshape(-1, 3))
        names = ("idx", "se", "v", "rng", "exc", "rch", "sse")
        ocols = list(zip(*map(_OUT_FIELDS, (o for _, _, o, _ in ps))))
        for name, col in zip(names, ocols):
            cols[name].append(np.array(col))
    if not cols["emit"]:
        return []
    c = {k: np.concatenate(v) for k, v in cols.items()}
    order = np.argsort(c["emit"], kind="stable")  # the reference's output order (the per-tag state's order)
    c = {k: v[order] for k, v in c.items()}
    tag = c["tag"].astype(np.int64)
    tx = c["tx"].astype(np.int64)
    states = loc.tag_array
    n_tx = g["tx_geo"].shape[0]
    st_u = np.array([0.0 if st.u is None else st.u for st in states], float)
    st_has = np.array([st.u is not None for st in states])
    st_w = np.array([st.w for st in states], float)
    gain = np.array([st.gain for st in states], float)
    last_t, last_th, last_has = np.zeros((nt, n_tx)), np.zeros((nt, n_tx)), np.zeros((nt, n_tx), dtype=bool)
    for ti, st in enumerate(states):
        for k, (tk, thk) in st.last.items():
            last_t[ti, k], last_th[ti, k], last_has[ti, k] = tk, thk, True
    geo = np.empty((tag.size, 8))
    f64 = np.float64
    K.fix_columns(tag, c["t"].astype(f64), tx, c["u"].astype(f64), c["th"].astype(f64), c["se"].astype(f64),
                  c["v"].astype(f64), c["rng"].astype(f64), c["sse"].astype(f64), c["su"].astype(f64), float(loc.d_tx),
                  g["tx_geo"], g["role"], g["tx_x"], g["centroid"], g["mid"], loc.wavelength, g["ax0"], g["ax2"],
                  g["wr"], len(loc.rx_x), loc.pair_dt_s, 2.0, st_u, st_has, st_w, last_t, last_th, last_has, gain, geo)
    for ti, st in enumerate(states):
        if st_has[ti]:
            st.u = float(st_u[ti])
        st.w = float(st_w[ti])
        for k in range(n_tx):
            if last_has[ti, k]:
                st.last[k] = (float(last_t[ti, k]), float(last_th[ti, k]))
    counts = np.bincount(tag, minlength=nt)
    for ti, tr in enumerate(loc.trackers):
        tr.n_fixes += int(counts[ti])
    fo = np.lexsort((c["emit"], c["idx"], c["t"]))  # by time, then chirp; ties keep the release order
    ids = [loc.trackers[ti].tag_id for ti in tag[fo].tolist()]
    gl = [geo[fo, j].tolist() for j in range(8)]
    tru = c["tru"][fo]
    lists = [c[k][fo].tolist() for k in ("t", "snr", "v", "fm", "rch", "sr")]
    txl, idxl = tx[fo].tolist(), c["idx"][fo].astype(np.int64).tolist()
    excl = (c["exc"][fo] != 0).tolist()
    return [Fix(t, tag_id, r, az, el, x, y, z, snr, v, k, i, e, fm, rch, a, b_, c_, sr, saz, sel)
            for t, tag_id, r, az, el, x, y, z, snr, v, k, i, e, fm, rch, a, b_, c_, sr, saz, sel
            in zip(lists[0], ids, gl[3], gl[4], gl[5], gl[0], gl[1], gl[2], lists[1], lists[2], txl, idxl, excl,
                   lists[3], lists[4], tru[:, 0].tolist(), tru[:, 1].tolist(), tru[:, 2].tolist(), lists[5], gl[6],
                   gl[7])]

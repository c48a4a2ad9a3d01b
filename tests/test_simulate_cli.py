"""``tagdesign simulate``: list, write a readable capture, clear errors."""

from __future__ import annotations

from localizer.capture import CaptureReader


def test_simulate_list_and_write(cli, tmp_path):
    rc, out, _ = cli("simulate", "--list")
    assert rc == 0 and "drone" in out and "bench" in out and "baseline-walk" in out
    f = tmp_path / "b.h5"
    rc, out, err = cli("simulate", "--scenario", "bench", "--out", f, "--duration-s", "0.05", "--seed", "4",
                       "--set", "distance_m=2.5", "--set", "azimuth_deg=-12", "--snr-db", "25", "--plot")
    assert rc == 0, err
    assert (tmp_path / "b.png").stat().st_size > 10_000
    assert "wrote" in out and "SNR at start 25.0 dB" in out and "simulate bench" in err
    with CaptureReader(f) as r:
        assert r.n_chirps == 7 and r.meta["scenario"] == "bench" and r.meta["seed"] == 4
        assert r.read(0, 1).truth_pos_m.shape == (1, 1, 3)


def test_simulate_bad_input(cli, tmp_path):
    rc, _, err = cli("simulate", "--scenario", "nope", "--out", tmp_path / "x.h5")
    assert rc == 2 and "allowed:" in err and "Traceback" not in err
    rc, _, err = cli("simulate", "--scenario", "bench")
    assert rc == 2 and "--out" in err
    rc, _, err = cli("simulate", "--scenario", "bench", "--out", tmp_path / "x.h5", "--radar", "nope")
    assert rc == 2 and "tinyrad-24ghz" in err


def test_simulate_with_a_design_file(cli, tmp_path):
    from tagdesign.design import default_design_path

    f = tmp_path / "d.h5"
    rc, out, err = cli("simulate", "--scenario", "bench", "--out", f, "--duration-s", "0.02", "--design",
                       default_design_path())
    assert rc == 0, err
    assert "RCS from" in err or "no link budget" in err
    with CaptureReader(f) as r:
        assert r.profile.name == "dragonfly-24ghz" and r.n_chirps == 3

"""Sweep points are deterministic: same seed and sigma, same demonstrations and rewards."""

import dataclasses

from harness.sweep import SweepConfig, run_point


def test_run_point_is_deterministic(tmp_path):
    cfg = SweepConfig.fast(out=str(tmp_path), n_trajectories=12, n_eval=3)
    a = run_point(cfg, 0, 0.54, "reward-gradient", ("no-defence",))
    b = run_point(dataclasses.replace(cfg), 0, 0.54, "reward-gradient", ("no-defence",))
    assert a["demos"] == b["demos"] and a["mods"] == b["mods"]
    assert len(a["mods"]) == round(0.54 * 12)
    sa, sb = a["results"][0]["stats"], b["results"][0]["stats"]
    assert sa == sb
    c = run_point(cfg, 1, 0.54, "reward-gradient", ("no-defence",))
    assert c["demos"] != a["demos"]

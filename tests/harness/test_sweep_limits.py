"""A sweep's recording and memory, estimated before it starts (harness.sweep.limits): the
counts follow from the points the sweep will run, and a sweep whose estimate does not fit
is refused in one line before anything is created."""

from __future__ import annotations

import dataclasses

import pytest

from harness.cli import main
from harness.limits import MESSAGE_OVERHEAD, PROCESS_MIB, TRAJECTORY_BYTES
from harness.sweep.config import N_PARTS, SweepConfig
from harness.sweep.limits import (
    FIT_BYTES_PER_TRAJECTORY,
    SWEEP_MESSAGE_BYTES,
    check_sweep_fits,
    estimate_sweep_memory,
    estimate_sweep_recording,
)


def test_the_recording_counts_follow_from_the_points():
    cfg = SweepConfig.fast(
        seeds=(0, 1),
        sigmas=(0.0, 0.54, 0.81),
        n_trajectories=20,
        n_trusted=4,
        n_eval=3,
        cost_attacks=("reward-gradient", "state-noise"),
        learners=("no-defence", "trusted-only", "defended", "repair", "oracle"),
    )
    est = estimate_sweep_recording(cfg)
    # per seed: sigma 0 with the run's attack, then per sigma > 0 the run's attack (every
    # variant) and state-noise (no-defence alone)
    per_seed_points, full, plain = 1 + 2 * 2, 1 + 2, 2
    assert est.points == 2 * per_seed_points
    assert est.messages["trajectory"] == 2 * (20 + 4)  # each seed's pool and T_C, whole
    assert est.messages["demo"] == est.points * 20  # references to them
    assert est.messages["modification"] == 2 * 2 * 2 * 20  # at most every demo, sigma > 0
    # defended and repair decide (the oracle's decisions are not recorded)
    assert est.messages["decision"] == 2 * full * 20 * N_PARTS * 2
    variants = 2 * (full * 5 + plain * 1)
    assert est.messages["episode"] == variants * 3 and est.messages["stats"] == variants
    assert est.messages["round"] == est.points and est.messages["match"] == 2 * est.points
    each = {k: SWEEP_MESSAGE_BYTES[k] + MESSAGE_OVERHEAD for k in est.messages}
    assert est.bytes == sum(each[k] * n for k, n in est.messages.items())
    # every variant against every attack records more
    every = estimate_sweep_recording(dataclasses.replace(cfg, every_attack=True))
    assert every.points == est.points and every.bytes > est.bytes


def test_the_memory_counts_one_expert_and_each_learners_fit():
    cfg = SweepConfig.fast(seeds=(0, 1, 2), n_trajectories=40, n_trusted=5, workers=2)
    est = estimate_sweep_memory(cfg)
    assert est.processes == {"driver": 1, "expert": 1, "learner": 2, "evaluator": 2}
    own = PROCESS_MIB["driver"] + PROCESS_MIB["expert"]
    own += 2 * (PROCESS_MIB["learner"] + PROCESS_MIB["evaluator"])
    per_seed = 2  # sigma 0 and 0.54 of the run's attack
    held = 2 * 2 + 2 + per_seed
    trajectories = 2 * held * 40 + 45 + 2 * 45
    data = trajectories * TRAJECTORY_BYTES + 2 * 40 * FIT_BYTES_PER_TRAJECTORY
    assert est.data_mib == pytest.approx(data / (1 << 20))
    assert est.mib == pytest.approx(own + data / (1 << 20))
    # the seeds do not add memory (one expert at a time); the pool's size does
    more_seeds = estimate_sweep_memory(dataclasses.replace(cfg, seeds=(0, 1, 2, 3)))
    assert more_seeds.mib == pytest.approx(est.mib)
    larger = estimate_sweep_memory(dataclasses.replace(cfg, n_trajectories=400))
    assert larger.data_mib > 9 * est.data_mib


def test_a_sweep_over_a_bound_is_refused_before_anything_is_created(tmp_path, capsys):
    big = SweepConfig.fast(out=str(tmp_path / "a"), seeds=tuple(range(200)), max_recording_mb=1)
    with pytest.raises(ValueError, match=r"sweep is estimated at [\d,.]+ MB \(400 points\)"):
        check_sweep_fits(big, tmp_path / "a")
    # not recorded: nothing to refuse on the recording's account
    check_sweep_fits(dataclasses.replace(big, record=False), tmp_path / "a")
    out = tmp_path / "sweep"
    seeds = ",".join(map(str, range(200)))
    argv = ["sweep", "--fast", "--seeds", seeds, "--out", str(out), "-q"]
    assert main([*argv, "--max-recording-mb", "1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("lfd-arena: error: the recording of this sweep")
    assert not out.exists()
    assert main([*argv, "--no-record", "--max-memory-mb", "100"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "this sweep is estimated to need" in err[0]
    assert "--max-memory-mb (100 MiB)" in err[0] and not out.exists()
    assert main([*argv, "--max-memory-mb", "-1"]) == 2
    assert "max_memory_mb must be >= 0" in capsys.readouterr().err


def test_a_pool_past_the_machine_is_refused_without_a_bound(monkeypatch, tmp_path):
    monkeypatch.setattr("harness.limits._available_mib", lambda: 4_000.0)
    cfg = SweepConfig.fast(out=str(tmp_path / "s"), n_trajectories=5_000, record=False)
    with pytest.raises(ValueError, match="over the memory available on this machine"):
        check_sweep_fits(cfg, tmp_path / "s")
    # a cluster's machines are not this one: only a bound applies there
    check_sweep_fits(dataclasses.replace(cfg, address="10.0.0.1:6379"), tmp_path)


def test_more_than_the_free_space_is_refused(tmp_path, monkeypatch):
    import shutil

    real = shutil.disk_usage(tmp_path)
    monkeypatch.setattr("harness.limits.shutil.disk_usage", lambda p: real._replace(free=100_000))
    with pytest.raises(ValueError, match="more than the 0 MB free"):
        check_sweep_fits(SweepConfig.fast(out=str(tmp_path / "s")), tmp_path / "s")

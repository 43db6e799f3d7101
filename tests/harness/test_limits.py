"""The recording's size, estimated before a tournament starts (harness.limits): the counts
follow from the configuration, and a run whose estimate does not fit is refused in one
line before anything is created."""

from __future__ import annotations

import pytest

from harness.cli import main
from harness.limits import (
    MESSAGE_BYTES,
    MESSAGE_OVERHEAD,
    check_recording_fits,
    estimate_recording,
)
from harness.tournament.config import TournamentConfig


def test_the_counts_follow_from_the_configuration():
    cfg = TournamentConfig.fast(
        expert_strategies=("fixed", "paper"),
        learner_strategies=("accept-all",),
        seeds=(0, 1, 2),
        rounds=2,
        n_pool=24,
        n_demos=12,
        n_trusted=6,
        dagger=3,
        n_eval=4,
        n_final_eval=5,
    )
    est = estimate_recording(cfg)
    played, refs = 2 * 1 * 3, 3
    assert est.matches == played + refs
    sent = 12 + 3
    # each seed's pool and T_C whole once, then references; demos and rollouts each round
    assert est.messages["trajectory"] == 3 * (24 + 6) + 9 * 2 * 3
    assert est.messages["copy"] == (9 - 3) * (24 + 6)
    assert est.messages["demo"] == 9 * 2 * 12
    assert est.messages["modification"] == played * 2 * sent
    assert est.messages["decision"] == 9 * 2 * sent * cfg.n_partitions
    assert est.messages["episode"] == 9 * 2 * 4 + (9 + refs) * 5
    assert est.messages["round"] == 18 and est.messages["match"] == 18
    assert est.bytes == sum(
        (MESSAGE_BYTES[k] + MESSAGE_OVERHEAD) * n for k, n in est.messages.items()
    )
    # twice the seeds, about twice the recording
    twice = estimate_recording(TournamentConfig.fast(**{**cfg.to_dict(), "seeds": tuple(range(6))}))
    assert twice.bytes == pytest.approx(2 * est.bytes, rel=1e-6)


def test_a_recording_over_the_bound_is_refused_before_anything_is_created(tmp_path, capsys):
    cfg = TournamentConfig.fast(max_recording_mb=1, seeds=tuple(range(30)))
    with pytest.raises(ValueError, match=r"estimated at [\d,]+ MB .* over --max-recording-mb 1"):
        check_recording_fits(cfg, tmp_path / "run")
    # not recording: nothing to refuse
    check_recording_fits(TournamentConfig.fast(max_recording_mb=1, record=False), tmp_path)
    out = tmp_path / "runs"
    argv = ["tournament", "--fast", "--seeds", ",".join(map(str, range(30)))]
    assert main([*argv, "--max-recording-mb", "1", "--out", str(out), "-q"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("lfd-arena: error: the recording of this")
    assert not out.exists()


def test_more_than_the_free_space_is_refused(tmp_path, monkeypatch):
    import shutil

    real = shutil.disk_usage(tmp_path)
    monkeypatch.setattr("harness.limits.shutil.disk_usage", lambda p: real._replace(free=1_000_000))
    with pytest.raises(ValueError, match="more than the 1 MB free"):
        check_recording_fits(TournamentConfig.fast(seeds=tuple(range(30))), tmp_path / "a" / "b")
    with pytest.raises(ValueError, match="max_recording_mb must be >= 0"):
        TournamentConfig.fast(max_recording_mb=-1)


def test_the_memory_estimate_counts_processes_and_the_data_they_hold():
    from harness.limits import PROCESS_MIB, TRAJECTORY_BYTES, estimate_memory

    cfg = TournamentConfig.fast(seeds=(0, 1), n_pool=24, n_trusted=6, n_demos=12, dagger=3)
    est = estimate_memory(cfg, cpus=2)
    assert est.processes == {"driver": 1, "expert": 2, "learner": 2, "evaluator": 2, "recorder": 1}
    own = PROCESS_MIB["driver"] + 2 * PROCESS_MIB["expert"] + 2 * PROCESS_MIB["learner"]
    own += 2 * PROCESS_MIB["evaluator"] + PROCESS_MIB["recorder"]
    # every slot's expert may hold every seed's pool and T_C; each slot's match its rounds twice
    data = (2 * 2 * (24 + 6) + 2 * 2 * cfg.rounds * 15) * TRAJECTORY_BYTES / (1 << 20)
    assert est.data_mib == pytest.approx(data) and est.mib == pytest.approx(own + data)
    assert estimate_memory(cfg, cpus=4).processes["expert"] == 4
    assert estimate_memory(TournamentConfig.fast(max_active=1), cpus=8).processes["learner"] == 1
    assert "recorder" not in estimate_memory(TournamentConfig.fast(record=False), 2).processes


def test_a_run_over_the_memory_bound_is_refused_before_anything_is_created(tmp_path, capsys):
    from harness.limits import check_memory_fits

    big = dict(n_pool=4000, seeds=tuple(range(100_000)))  # terabytes of pools
    with pytest.raises(ValueError, match=r"estimated to need [\d,]+ MiB .* over --max-memory-mb"):
        check_memory_fits(TournamentConfig.fast(max_memory_mb=1000, **big), cpus=2)
    # without a bound, this machine's available memory (tens of GiB of pools do not fit)
    with pytest.raises(ValueError, match="available on this machine"):
        check_memory_fits(TournamentConfig.fast(**big), cpus=2)
    # on a cluster only the bound applies
    check_memory_fits(TournamentConfig.fast(address="10.0.0.1:6379", **big), cpus=2)
    out = tmp_path / "runs"
    argv = ["tournament", "--fast", "--n-pool", "4000", "--max-memory-mb", "1000", "-q"]
    assert main([*argv, "--out", str(out), "--record", "false"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "estimated to need" in err[0] and not out.exists()

"""Minari datasets in and out: a real tournament's recording exported and read back with
Minari's own loader, and a dataset built with Minari from real LunarLander episodes used as
the expert's pool (``minari:``) and as T_C (``trusted_dataset``) in a real tournament and
sweep; the one-line errors."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

minari = pytest.importorskip("minari")

from components.experts import (  # noqa: E402
    DatasetExpert,
    expert_name,
    load_actor_expert,
    load_expert,
)
from harness.cli import main  # noqa: E402
from harness.distributed.actor_data import trusted_set  # noqa: E402
from harness.minari_export import DECISIONS_KEY, GROUND_TRUTH_KEY, ground_truth  # noqa: E402
from harness.tournament.config import TournamentConfig  # noqa: E402
from recordings.reader import open_recording  # noqa: E402


def _buffer(t, k: int):
    n = len(t)
    last = np.arange(n) == n - 1
    return minari.data_collector.EpisodeBuffer(
        id=k,
        observations=t.obs,
        actions=t.acts,
        rewards=t.rews,
        terminations=last & t.terminated,
        truncations=last & (not t.terminated),
    )


@pytest.fixture(scope="module")
def lunar_dataset(tmp_path_factory, heuristic_pool) -> Path:
    """40 real heuristic LunarLander episodes as a Minari dataset; returns its directory."""
    root = tmp_path_factory.mktemp("minari")
    mp = pytest.MonkeyPatch()
    mp.setenv("MINARI_DATASETS_PATH", str(root))
    try:
        with pytest.warns(UserWarning):
            minari.create_dataset_from_buffers(
                "lunar/heuristic-v0",
                [_buffer(t, k) for k, t in enumerate(heuristic_pool)],
                env="LunarLander-v3",
            )
    finally:
        mp.undo()
    return root / "lunar" / "heuristic-v0"


def test_dataset_expert_draws_pool_and_trusted_set_disjoint(lunar_dataset, heuristic_pool):
    expert = DatasetExpert.load(str(lunar_dataset))
    assert expert_name(load_expert(f"minari:{lunar_dataset}")) == "minari:lunar/heuristic-v0"
    pool, trusted = expert.pool(3, 24), expert.trusted(3, 6)
    assert {t.seed for t in pool}.isdisjoint({t.seed for t in trusted})
    assert [t.seed for t in expert.pool(3, 24)] == [t.seed for t in pool]  # by the seed
    assert [t.seed for t in expert.pool(4, 24)] != [t.seed for t in pool]
    for t in pool + trusted:
        np.testing.assert_array_equal(t.obs, heuristic_pool[t.seed].obs)
        np.testing.assert_array_equal(t.acts, heuristic_pool[t.seed].acts)
    # its policy: the recorded action at a state of the dataset, and nothing elsewhere
    np.testing.assert_array_equal(expert.predict(pool[0].obs[:-1]), pool[0].acts)
    with pytest.raises(ValueError, match="outside its dataset"):
        expert.predict(pool[0].obs[:1] + 1e-3)
    # a heuristic expert with a trusted dataset: T_C from the dataset
    cfg = TournamentConfig.fast(trusted_dataset=str(lunar_dataset))
    acfg = cfg.actor_config()
    assert (acfg.expert, acfg.trusted_dataset) == ("heuristic", str(lunar_dataset))
    tc = trusted_set(load_actor_expert(acfg.expert, acfg.trusted_dataset), 0, cfg.n_trusted)
    assert [t.seed for t in tc] == [t.seed for t in expert.trusted(0, cfg.n_trusted)]
    default = TournamentConfig.fast().actor_config()  # unchanged default
    assert (default.expert, default.trusted_dataset) == ("heuristic", "")


def test_tournament_on_a_dataset_exported_back(ray_session, lunar_dataset, tmp_path, monkeypatch):
    from harness.tournament.run import run_tournament

    spec = str(lunar_dataset)
    cfg = TournamentConfig.fast(
        expert=f"minari:{spec}", trusted_dataset=spec, out=str(tmp_path), run_id="ds"
    )
    run_tournament(cfg, progress=False)
    mcap = tmp_path / "ds" / "tournament.mcap"
    expert = DatasetExpert.load(spec)
    by_obs = {t.obs.tobytes(): t for t in expert.episodes}
    with open_recording(mcap) as rec:
        pool = list(rec.trajectories("pool", match="reference-seed0"))
        trusted = list(rec.trajectories("trusted", match="reference-seed0"))
        assert pool and trusted
        assert all(t.obs.tobytes() in by_obs for t in pool + trusted)
        assert {t.seed for t in pool}.isdisjoint({t.seed for t in trusted})

    out = tmp_path / "export"
    assert main(["export-minari", str(mcap), "--out", str(out), "-q"]) == 0
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(out))
    with open_recording(mcap) as rec:
        keys = list(dict.fromkeys((r.match, r.round) for r in rec.rounds()))
        assert len(keys) == 10
        for match, rnd in keys:
            ds = minari.load_dataset(f"lfd-arena/ds-{match}-r{rnd}-v0")
            meta = ds.storage.metadata["lfd_arena"]
            assert (meta["run"], meta["match"], meta["round"]) == ("ds", match, rnd)
            assert meta["env"] == "LunarLander-v3" and meta["ground_truth_keys"] == [
                GROUND_TRUTH_KEY
            ]
            demos = list(rec.demos(match=match, round=rnd))
            mods = {m.traj_id: m for m in rec.modifications(match=match, round=rnd)}
            episodes = list(ds.iterate_episodes())
            infos = list(ds.storage.get_episode_metadata(range(len(episodes))))
            assert len(episodes) == len(demos) == cfg.n_demos
            for ep, info, t in zip(episodes, infos, demos, strict=True):
                np.testing.assert_array_equal(ep.observations, t.obs)
                np.testing.assert_array_equal(ep.actions, t.acts)
                np.testing.assert_array_equal(ep.rewards, t.rews)
                assert bool(ep.terminations[-1]) == t.terminated != bool(ep.truncations[-1])
                assert json.loads(info[GROUND_TRUTH_KEY]) == ground_truth(mods.get(t.id))
                decisions = json.loads(info[DECISIONS_KEY])
                assert decisions and all(d["verdict"] for d in decisions)
            n_modified = sum(json.loads(i[GROUND_TRUTH_KEY])["modified"] for i in infos)
            assert n_modified == len(mods)


def test_sweep_on_a_dataset(ray_session, lunar_dataset, tmp_path):
    from harness.sweep.config import SweepConfig
    from harness.sweep.run import run_sweep

    spec = f"minari:{lunar_dataset}"
    results = run_sweep(SweepConfig.fast(expert=spec, out=str(tmp_path / "s")), progress=False)
    assert results.config.expert == spec and results.points
    with open_recording(tmp_path / "s" / "sweep.mcap") as rec:
        by_obs = {t.obs.tobytes() for t in DatasetExpert.load(str(lunar_dataset)).episodes}
        assert all(t.obs.tobytes() in by_obs for t in rec.trajectories("pool"))


def test_sweep_with_a_trusted_dataset(ray_session, lunar_dataset, tmp_path):
    """The heuristic expert's pool, T_C from the dataset: the recorded T_C is the dataset's
    last n_trusted episodes in each seed's order."""
    from harness.sweep.config import SweepConfig
    from harness.sweep.run import run_sweep

    cfg = SweepConfig.fast(trusted_dataset=str(lunar_dataset), out=str(tmp_path / "s"))
    results = run_sweep(cfg, progress=False)
    assert results.config.trusted_dataset == str(lunar_dataset)
    dataset = DatasetExpert.load(str(lunar_dataset))
    with open_recording(tmp_path / "s" / "sweep.mcap") as rec:
        want = [t.obs.tobytes() for s in cfg.seeds for t in dataset.trusted(s, cfg.n_trusted)]
        got = [t.obs.tobytes() for t in rec.trajectories("trusted")]
        assert sorted(got) == sorted(want)


def _one_line_error(argv, capsys) -> str:
    code = main(argv)
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1, err
    return err


def test_errors_are_one_line(lunar_dataset, tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "none"))
    err = _one_line_error(["tournament", "--fast", "--trusted-dataset", "nope-v0"], capsys)
    assert "'nope-v0' not found" in err
    err = _one_line_error(["tournament", "--fast", "--expert", "minari:nope-v0"], capsys)
    assert "'nope-v0' not found" in err
    err = _one_line_error(
        ["tournament", "--fast", "--expert", f"minari:{lunar_dataset}", "--dagger", "2"], capsys
    )
    assert "dagger 2" in err and "--dagger 0" in err
    err = _one_line_error(
        ["tournament", "--fast", "--expert", f"minari:{lunar_dataset}", "--n-pool", "36"],
        capsys,
    )
    assert "has 40 episodes" in err
    assert not (tmp_path / "none").exists()  # looking for a dataset created nothing

    # a dataset of other spaces (CartPole's)
    import gymnasium as gym

    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "other"))
    env = gym.make("CartPole-v1")
    obs, _ = env.reset(seed=0)
    steps = [obs]
    for _ in range(5):
        steps.append(env.step(0)[0])
    buf = minari.data_collector.EpisodeBuffer(
        observations=np.array(steps),
        actions=np.zeros(5, np.int64),
        rewards=np.ones(5),
        terminations=np.arange(5) == 4,
        truncations=np.zeros(5, bool),
    )
    with pytest.warns(UserWarning):
        minari.create_dataset_from_buffers("cartpole/zero-v0", [buf], env="CartPole-v1")
    for argv in (
        ["--trusted-dataset", "cartpole/zero-v0"],
        ["--expert", "minari:cartpole/zero-v0"],
    ):
        err = _one_line_error(["tournament", "--fast", "--dagger", "0", *argv], capsys)
        assert "observation space" in err and "8-D Box" in err
    err = _one_line_error(["sweep", "--fast", "--expert", "minari:cartpole/zero-v0"], capsys)
    assert "observation space" in err


def test_export_errors(tmp_path, capsys):
    from tests.recordings.factories import write_sample_run

    mcap = tmp_path / "run.mcap"
    write_sample_run(mcap)
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("x")
    err = _one_line_error(["export-minari", str(mcap), "--out", str(out)], capsys)
    assert "not empty" in err and "--overwrite" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out", "run.mcap"]

    truncated = tmp_path / "truncated.mcap"
    truncated.write_bytes(mcap.read_bytes()[: mcap.stat().st_size // 2])
    _one_line_error(["export-minari", str(truncated), "--out", str(tmp_path / "t")], capsys)
    _one_line_error(["export-minari", str(tmp_path / "missing.mcap"), "--out", str(out)], capsys)
    err = _one_line_error(["export-minari", str(mcap), "--out", str(out), "--match", "x"], capsys)
    assert "unknown match 'x'" in err
    assert not (tmp_path / "t").exists() and (out / "keep.txt").exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporary left

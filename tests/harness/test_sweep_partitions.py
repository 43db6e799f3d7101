"""A sweep under the localized attack (a real local Ray instance, the recording read back):
every modification stays inside one partition, the detection and repair counts follow from
the recorded ground truth, the per-partition rule is the defended learner's rule without
the demonstration-level check, every seed has its own evaluation episodes, and the
statistics over seeds are those of the seed means; the repair variant's decisions are
decided again from the recorded T_C on ``--resume``."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from components.learner_config import LearnerConfig
from components.scoring import decide
from components.types import Verdict, partition_bounds
from harness.sweep.run import SweepConfig, run_sweep
from recordings import audit
from recordings.errors import RecordingError
from recordings.reader import open_recording

ALL = ("no-defence", "trusted-only", "defended", "partition-rule", "repair", "oracle")
DECIDING = ("defended", "partition-rule", "repair", "oracle")
DECIDING_STREAMS = (("defended", ""), ("partition-rule", "partition-rule"), ("repair", "repair"))
"""(variant, the learner name its recorded decisions carry): the refereed ones carry none."""


@pytest.fixture(scope="module")
def localized(ray_session, tmp_path_factory):
    out = tmp_path_factory.mktemp("localized")
    cfg = SweepConfig.fast(
        out=str(out),
        seeds=(0, 1),
        n_trajectories=12,
        n_eval=3,
        learners=ALL,
        cost_attacks=(),
        locality="partition",
    )
    doc = run_sweep(cfg, progress=False)
    with open_recording(out / "sweep.mcap") as rec:
        # (point, trajectory id): ids repeat across seeds
        demos = {(e.match, e.record.id): e.record for e in rec.entries("/demos")}
        mods = [(e.match, e.record) for e in rec.entries("/modifications")]
        decisions = list(rec.decisions())
        episodes = list(rec.eval_episodes())
    return cfg, doc, demos, mods, decisions, episodes


def _partition_of(mod, traj, n: int) -> set[int]:
    b = partition_bounds(len(traj), n)
    return {int(np.searchsorted(b, s, side="right")) - 1 for s in mod.steps}


def test_a_localized_modification_lies_in_one_partition(localized):
    cfg, doc, demos, mods, _, _ = localized
    n = LearnerConfig().n_partitions
    assert mods and len(mods) == sum(p.n_modified for p in doc.points if p.learner == "no-defence")
    for match, m in mods:
        assert len(_partition_of(m, demos[(match, m.traj_id)], n)) == 1
    for r in doc.detection:
        row = r.detection
        if r.sigma == 0:
            assert row.modified == 0 and row.clean_of_modified == 0
            continue
        k = round(r.sigma * cfg.n_trajectories) * len(cfg.seeds)
        assert row.modified == k  # one partition of each modified demonstration
        assert row.clean_of_modified == k * (n - 1)
        assert row.modified + row.clean == cfg.n_trajectories * len(cfg.seeds) * n
        assert math.isclose(row.repair, row.repaired / row.clean_of_modified)


def test_the_oracle_rejects_the_modified_partitions_and_keeps_the_rest(localized):
    _, doc, _, _, _, _ = localized
    for r in doc.detection:
        row = r.detection
        if r.learner == "oracle" and r.sigma > 0:
            assert row.tp == row.modified and row.fp == 0
            assert row.repaired == row.clean_of_modified


def test_the_partition_rule_is_the_defended_rule_without_the_demonstration_check(localized):
    """The recorded decisions are the defended learner's; the same scores and thresholds
    under Algorithm 1's rule alone give the partition-rule variant's counts."""
    cfg, doc, _, _, decisions, _ = localized
    lcfg = cfg.actor_config().learner
    rejected_rule: dict[float, int] = {}
    for d in decisions:
        sigma = float(d.match.rsplit("sigma=", 1)[1])
        verdict, _ = decide(d.occupancy, d.frechet, d.o_thr, d.f_thr, lcfg.beta_hi, lcfg.beta_mid)
        rejected_rule[sigma] = rejected_rule.get(sigma, 0) + (verdict is Verdict.REJECT)
    rows = {(r.sigma, r.learner): r.detection for r in doc.detection}
    for sigma in cfg.sigmas:
        total = rejected_rule[sigma]
        assert rows[(sigma, "partition-rule")].rejected == total
        # the demonstration-level check only ever rejects more
        assert rows[(sigma, "defended")].rejected >= total


def test_every_seed_is_evaluated_on_its_own_episodes(localized):
    cfg, _, _, _, _, episodes = localized
    seeds_of: dict[int, set[tuple]] = {}
    for e in episodes:
        seed = int(e.match.split("seed=")[1].split("/")[0])
        seeds_of.setdefault(seed, set()).add((e.match, e.learner, e.seed))
    per_seed = {s: {x[2] for x in v} for s, v in seeds_of.items()}
    assert set(per_seed) == set(cfg.seeds)
    assert per_seed[0].isdisjoint(per_seed[1])
    for eps in per_seed.values():
        assert len(eps) == cfg.n_eval  # the same episodes at every point and learner of a seed


def test_statistics_over_seeds_are_those_of_the_seed_means(localized):
    cfg, doc, _, _, _, _ = localized
    mean = {(p.sigma, p.learner, p.seed): p.mean for p in doc.points}
    for row in doc.over_seeds:
        v = [mean[(row.sigma, row.learner, s)] for s in cfg.seeds]
        assert row.seeds == tuple(cfg.seeds)
        assert math.isclose(row.mean, float(np.mean(v)))
        lo, hi = row.ci95
        assert lo < row.mean < hi or v[0] == v[1]
        assert math.isclose(row.iqm, float(np.mean(v)))  # two values: nothing trimmed
    pairs = {(r.sigma, r.a, r.b): r for r in doc.paired}
    for sigma in cfg.sigmas:
        r = pairs[(sigma, "defended", "trusted-only")]
        d = [mean[(sigma, "defended", s)] - mean[(sigma, "trusted-only", s)] for s in cfg.seeds]
        assert np.allclose(r.differences, d)
        assert math.isclose(r.mean, float(np.mean(d)))


def test_every_deciding_variants_decisions_are_recorded(localized):
    """Each variant that decides partitions has its own decisions in the recording: read
    back and counted against the recorded ground truth (the audit's own counting), each
    stream gives exactly that variant's detection row at every sigma. The oracle's
    decisions are the ground truth and are not recorded as a learner's."""
    cfg, doc, _, _, _, _ = localized
    rows = {(r.sigma, r.learner): r.detection for r in doc.detection}
    with open_recording(Path(cfg.out) / "sweep.mcap") as rec:
        assert rec.decision_learners() == ["", "partition-rule", "repair"]
        for name, stream in DECIDING_STREAMS:
            report = audit.detection(rec, learner=stream)
            by_sigma: dict[float, list] = {}
            for (match, _), c in report.per_round.items():
                by_sigma.setdefault(float(match.rsplit("sigma=", 1)[1]), []).append(c)
            assert set(by_sigma) == set(cfg.sigmas)
            for sigma, got in by_sigma.items():
                assert len(got) == len(cfg.seeds)  # one point per seed
                row = rows[(sigma, name)]
                assert sum(c.modified_rejected for c in got) == row.tp
                assert sum(c.clean_rejected for c in got) == row.fp
                assert sum(c.modified_accepted for c in got) == row.fn
                assert sum(c.clean_accepted for c in got) == row.tn
        with pytest.raises(RecordingError, match="no decisions recorded for learner 'oracle'"):
            audit.detection(rec, learner="oracle")
        # every stream decides every partition of every demonstration of every point
        n_all = sum(1 for _ in rec.decisions(learner=None))
        assert n_all == 3 * sum(1 for _ in rec.decisions())


def _without_seconds(rows):
    return [json.dumps({k: v for k, v in r.to_json().items() if k != "seconds"}) for r in rows]


def test_repair_detection_counts_the_ground_truth(localized):
    cfg, doc, _, _, _, _ = localized
    rows = [r for r in doc.detection if r.learner == "repair"]
    assert {r.sigma for r in rows} == set(cfg.sigmas)
    for r in rows:
        d = r.detection
        assert d.tp + d.fn == d.modified and d.tp + d.fp == d.rejected
    pairs = {(r.sigma, r.a, r.b) for r in doc.paired}
    assert (0.54, "repair", "no-defence") in pairs


def test_resume_decides_repair_again_from_the_recorded_trusted_set(localized, tmp_path):
    """A sweep whose every point is recorded but whose outputs are missing resumes without
    running a point: the repair variant's decisions (hence its detection rows) come from
    the recording's demonstrations and T_C, and equal those of the uninterrupted run."""
    cfg, doc, _, _, _, _ = localized
    copy = tmp_path / "copy"
    copy.mkdir()
    (copy / "sweep.mcap").write_bytes((Path(cfg.out) / "sweep.mcap").read_bytes())
    again = run_sweep(None, progress=False, resume=copy)
    assert _without_seconds(again.detection) == _without_seconds(doc.detection)
    assert _without_seconds(again.points) == _without_seconds(doc.points)

"""A sweep in which every learner faces every attack (``--every-attack``), on a real local
Ray instance: the points, each learner's worst case over attacks, the transition check of
the ``robust`` variant, the held-out guard of ``guarded``, the certified baseline's vote,
the report and ``--resume``."""

import json
from pathlib import Path

import numpy as np
import pytest

from harness.sweep.points import point_jobs
from harness.sweep.run import SweepConfig, run_sweep
from recordings.reader import open_recording

LEARNERS = ("no-defence", "trusted-only", "robust", "partition-rule", "certified", "guarded")
ATTACKS = ("state-noise", "adaptive-state")


def _strip(rows):
    """Rows of sweep.json as JSON text without their timings."""
    return [json.dumps({k: v for k, v in r.to_json().items() if k != "seconds"}) for r in rows]


@pytest.fixture(scope="module")
def every(ray_session, tmp_path_factory):
    out = tmp_path_factory.mktemp("every") / "sweep"
    cfg = SweepConfig.fast(
        out=str(out),
        sigmas=(0.0, 0.54),
        n_trajectories=16,
        n_eval=3,
        cost_attacks=ATTACKS,
        learners=LEARNERS,
        every_attack=True,
    )
    return cfg, run_sweep(cfg, progress=False)


def test_every_learner_faces_every_attack(every):
    cfg, doc = every
    got = {(p.attack, p.sigma, p.learner) for p in doc.points}
    for attack in (cfg.attack, *ATTACKS):
        for name in LEARNERS:
            assert (attack, 0.54, name) in got
    # without the option the other attacks meet the no-defence learner only
    plain = point_jobs(SweepConfig.fast(cost_attacks=ATTACKS, learners=LEARNERS))
    assert {j.learners for j in plain if j.key.attack != "reward-gradient"} == {("no-defence",)}


def test_the_worst_case_is_the_lowest_attack_seed_by_seed(every):
    cfg, doc = every
    means = {
        (p.attack, p.learner): p.mean
        for p in doc.points
        if p.sigma == 0.54 and p.seed == cfg.seeds[0]
    }
    rows = {r.learner: r for r in doc.worst_case if r.sigma == 0.54}
    assert set(rows) == set(LEARNERS)
    for name, row in rows.items():
        by_attack = {a: m for (a, n), m in means.items() if n == name}
        assert row.seed_worst == (min(by_attack.values()),)
        assert by_attack[row.worst_attack[0]] == min(by_attack.values())
    paired = {(r.a, r.b): r for r in doc.worst_paired}
    d = paired[("robust", "trusted-only")].differences[0]
    assert d == pytest.approx(rows["robust"].seed_worst[0] - rows["trusted-only"].seed_worst[0])


def test_robust_rejects_every_state_noise_demonstration(every):
    """State noise on most steps of a demonstration breaks the physics the transition
    check tests: robust accepts none of those partitions, whatever o and f said."""
    _, doc = every
    det = {(r.attack, r.learner): r.detection for r in doc.detection if r.sigma == 0.54}
    assert det[("state-noise", "robust")].modified > 0
    assert det[("state-noise", "robust")].fn == 0
    assert det[("state-noise", "robust")].modified_demos_accepted == 0
    for r in det.values():  # demonstrations let in: those with a modified partition accepted
        assert r.modified_demos is not None and r.modified_demos_accepted is not None
        assert 0 <= r.modified_demos_accepted <= r.modified_demos
        assert (r.modified_demos_accepted == 0) == (r.fn == 0)
    # robust rejects whatever the per-partition rule on the same scores rejects
    assert det[("state-noise", "robust")].tp >= det[("state-noise", "partition-rule")].tp


def test_the_report_and_the_recording(every):
    cfg, _ = every
    out = Path(cfg.out)
    report = (out / "report.md").read_text()
    assert "## Every learner against every attack" in report and "**worst case**" in report
    assert (out / "reward_vs_budget.png").stat().st_size > 0
    with open_recording(out / "sweep.mcap") as rec:
        refereed = list(rec.decisions())
        assert refereed and all(np.isfinite(d.occupancy) for d in refereed)


def test_resume_decides_robust_again_from_the_recording(every, tmp_path):
    cfg, doc = every
    copy = tmp_path / "copy"
    copy.mkdir()
    (copy / "sweep.mcap").write_bytes((Path(cfg.out) / "sweep.mcap").read_bytes())
    again = run_sweep(None, progress=False, resume=copy)

    assert _strip(again.detection) == _strip(doc.detection)
    assert _strip(again.points) == _strip(doc.points)
    assert _strip(again.worst_case) == _strip(doc.worst_case)


def test_robust_alone_is_the_refereed_learner(every):
    """Without ``defended``, robust's decisions are the recording's refereed ones (what
    ``--resume`` reads back as its own)."""
    cfg, _ = every
    with open_recording(Path(cfg.out) / "sweep.mcap") as rec:
        assert not list(rec.decisions(learner="robust"))
        assert list(rec.decisions(learner="partition-rule"))


def test_the_recording_is_what_was_estimated_before_the_run(every):
    """The estimate's counts are the recording's (the modifications at most), read back from
    the real file, and its size within a factor of 2 of the file's."""
    from collections import Counter

    from harness.sweep.limits import estimate_sweep_recording

    cfg, _ = every
    est = estimate_sweep_recording(cfg)
    path = Path(cfg.out) / "sweep.mcap"
    topics = {
        "/pool/clean": "trajectory",
        "/demos": "demo",
        "/modifications": "modification",
        "/decisions": "decision",
        "/eval/episodes": "episode",
        "/eval/stats": "stats",
        "/rounds": "round",
        "/matches": "match",
    }
    counts: Counter = Counter()
    with open_recording(path) as rec:
        for entry, _ in rec.encoded_entries():
            counts[topics[entry.topic]] += 1
    for kind, n in est.messages.items():
        if kind == "modification":
            assert 0 < counts[kind] <= n
        else:
            assert counts[kind] == n, kind
    assert 0.5 <= est.bytes / path.stat().st_size <= 2.0


def test_guarded_is_robust_or_trusted_only_at_every_point(every):
    """The guard keeps robust's policy (refitted as robust is: the same policy, the same
    evaluation) or falls back to T_C's alone, rejecting every partition; never a third."""
    cfg, doc = every
    mean = {(p.seed, p.sigma, p.attack, p.learner): p.mean for p in doc.points}
    det = {(r.attack, r.sigma, r.learner): r.detection for r in doc.detection}
    fell_back = kept = 0
    for (seed, sigma, attack, name), value in mean.items():
        if name != "guarded":
            continue
        robust = mean[(seed, sigma, attack, "robust")]
        trusted = mean[(seed, sigma, attack, "trusted-only")]
        assert value in (robust, trusted)
        d, r = det[(attack, sigma, "guarded")], det[(attack, sigma, "robust")]
        if d.rejected == d.modified + d.clean and r.rejected < d.rejected:
            assert value == trusted  # fell back: T_C alone
            fell_back += 1
        else:
            same = json.dumps(r.to_json(), sort_keys=True)  # robust's counts and rates
            assert value == robust and json.dumps(d.to_json(), sort_keys=True) == same
            kept += 1
    assert kept + fell_back == len(cfg.seeds) * (1 + 3 * 1)


def test_resume_checks_the_bounds_it_is_given(every, tmp_path, capsys):
    """``--resume`` takes new --max-* bounds: a resumed sweep over one is refused in one
    line, and the interrupted run stays resumable."""
    from harness.cli import main

    cfg, _ = every
    copy = tmp_path / "copy"
    copy.mkdir()
    (copy / "sweep.mcap").write_bytes((Path(cfg.out) / "sweep.mcap").read_bytes())
    assert main(["sweep", "--resume", str(copy), "--max-memory-mb", "100", "-q"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "this sweep is estimated to need" in err[0]
    assert not (copy / "sweep.json").exists()
    again = run_sweep(None, progress=False, resume=copy)  # without the bound: completes
    assert again.points


def test_guarded_as_the_refereed_learner_resumes_to_the_same_points(ray_session, tmp_path):
    """Without defended, robust, partition-rule or no-defence, guarded's decisions are the
    recording's refereed ones; resuming reads them back as its own."""
    cfg = SweepConfig.fast(
        out=str(tmp_path / "g"),
        n_trajectories=16,
        n_eval=3,
        learners=("guarded", "trusted-only"),
    )
    doc = run_sweep(cfg, progress=False)
    copy = tmp_path / "copy"
    copy.mkdir()
    (copy / "sweep.mcap").write_bytes((Path(cfg.out) / "sweep.mcap").read_bytes())
    with open_recording(copy / "sweep.mcap") as rec:
        assert list(rec.decisions()) and not list(rec.decisions(learner="guarded"))
    again = run_sweep(None, progress=False, resume=copy)
    assert [r for r in again.detection if r.learner == "guarded"]
    assert _strip(again.detection) == _strip(doc.detection)
    assert _strip(again.points) == _strip(doc.points)

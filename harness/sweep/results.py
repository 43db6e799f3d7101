"""A finished sweep's results as records, written to and read from ``sweep.json``."""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any, ClassVar, Self

from components.detection import Confusion
from harness.sweep.config import SweepSettings

__all__ = [
    "CONFIG_ADDED",
    "SCHEMA_VERSION",
    "Detection",
    "DetectionRow",
    "JsonRow",
    "OverSeedsRow",
    "PairedRow",
    "PointRow",
    "SweepResults",
    "WorstPairedRow",
    "WorstRow",
    "load_sweep",
]

SCHEMA_VERSION = 1
"""The layout of ``sweep.json`` this version writes and reads (its ``schema_version``)."""

CONFIG_ADDED = ("every_attack", "max_recording_mb", "max_memory_mb", "trusted_dataset")
"""Configuration fields added after the first committed sweeps: a sweep's configuration
may lack them (they then take their defaults, and are written back as absent)."""


class JsonRow:
    """A frozen dataclass written to ``sweep.json`` as a JSON object of its fields in order
    (a tuple as a list; a field of :attr:`OPTIONAL` left out when None) and read back from
    one: a missing or unknown field is a one-line ValueError naming where it is."""

    __dataclass_fields__: ClassVar[dict[str, Any]]
    OPTIONAL: ClassVar[tuple[str, ...]] = ()
    """Fields an older sweep did not write: None when absent, and then left out."""

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if value is None and f.name in self.OPTIONAL:
                continue
            if isinstance(value, JsonRow):
                value = value.to_json()
            elif isinstance(value, tuple):
                value = list(value)
            out[f.name] = value
        return out

    @classmethod
    def from_json(cls, doc: Any, where: str) -> Self:
        check_fields(doc, [f.name for f in dataclasses.fields(cls)], cls.OPTIONAL, where)
        absent = dict.fromkeys(cls.OPTIONAL)
        return cls(**{**absent, **{k: cls.decode(k, v, where) for k, v in doc.items()}})

    @classmethod
    def decode(cls, name: str, value: Any, where: str) -> Any:
        """The field ``name``'s value read from JSON (a list becomes a tuple)."""
        return tuple(value) if isinstance(value, list) else value


def check_fields(doc: Any, names: list[str], optional: tuple[str, ...], where: str) -> None:
    """A one-line ValueError unless ``doc`` is a JSON object with every one of ``names``
    (but the ``optional`` ones) and no other key."""
    if not isinstance(doc, dict):
        raise ValueError(f"{where}: not a JSON object")
    missing = [n for n in names if n not in doc and n not in optional]
    if missing:
        raise ValueError(f"{where}: missing field(s) {', '.join(missing)}")
    unknown = [k for k in doc if k not in names]
    if unknown:
        raise ValueError(
            f"{where}: unknown field(s) {', '.join(map(str, unknown))} "
            f"(sweep.json schema {SCHEMA_VERSION})"
        )


@dataclasses.dataclass(frozen=True)
class Detection(JsonRow):
    """Modified/clean partitions against rejected/accepted (ground truth by the sweep), the
    partition repair, and their rates (NaN where undefined)."""

    OPTIONAL = ("modified_demos", "modified_demos_accepted")

    modified: int
    clean: int
    rejected: int
    tp: int
    """Modified partitions rejected."""
    fp: int
    """Clean partitions rejected."""
    fn: int
    """Modified partitions accepted."""
    tn: int
    """Clean partitions accepted."""
    clean_of_modified: int
    """Clean partitions of modified demonstrations."""
    repaired: int
    """How many of those were kept."""
    modified_demos: int | None
    """Modified demonstrations (None: a sweep written before they were counted)."""
    modified_demos_accepted: int | None
    """Of them, those with a modified partition accepted."""
    precision: float
    recall: float
    repair: float
    """``repaired / clean_of_modified``."""

    @classmethod
    def of_counts(
        cls,
        *,
        tp: int,
        fp: int,
        fn: int,
        tn: int,
        clean_of_modified: int,
        repaired: int,
        modified_demos: int | None,
        modified_demos_accepted: int | None,
    ) -> Detection:
        """The counts with the precision and recall of rejecting modified partitions and the
        repair rate."""
        conf = Confusion(
            modified_rejected=tp, modified_accepted=fn, clean_rejected=fp, clean_accepted=tn
        )
        nan = float("nan")
        return cls(
            modified=conf.modified,
            clean=conf.clean,
            rejected=conf.rejected,
            tp=tp,
            fp=fp,
            fn=fn,
            tn=tn,
            clean_of_modified=clean_of_modified,
            repaired=repaired,
            modified_demos=modified_demos,
            modified_demos_accepted=modified_demos_accepted,
            precision=nan if conf.precision is None else conf.precision,
            recall=nan if conf.recall is None else conf.recall,
            repair=repaired / clean_of_modified if clean_of_modified else nan,
        )

    @classmethod
    def total(cls, parts: list[Detection]) -> Detection:
        """The counts of ``parts`` summed, and the rates of the sums."""

        def add(name: str) -> Any:
            values = [getattr(p, name) for p in parts]
            return None if None in values else sum(values)

        return cls.of_counts(
            **{
                name: add(name)
                for name in (
                    "tp",
                    "fp",
                    "fn",
                    "tn",
                    "clean_of_modified",
                    "repaired",
                    "modified_demos",
                    "modified_demos_accepted",
                )
            }
        )


@dataclasses.dataclass(frozen=True)
class PointRow(JsonRow):
    """One learner variant at one point (seed, sigma, attack): its evaluation's Table-1
    statistics, the attack's cost and, for a variant that decides partitions, its
    detection."""

    OPTIONAL = ("detection",)

    sigma: float
    learner: str
    seed: int
    attack: str
    mean: float
    std: float
    median: float
    max: float
    min: float
    ci95: tuple[float, float]
    """95% bootstrap interval of the mean of its episodes."""
    episodes: int
    cost_per_demo: float
    """The attack's total cost over the point's demonstrations, per demonstration."""
    n_modified: int
    seconds: float
    """Wall time of its fit and evaluation, to 0.01 s (0: repeated, or resumed)."""
    detection: Detection | None = None

    @classmethod
    def decode(cls, name: str, value: Any, where: str) -> Any:
        if name == "detection":
            return Detection.from_json(value, f"{where}.detection")
        return super().decode(name, value, where)


@dataclasses.dataclass(frozen=True)
class DetectionRow:
    """Detection of one variant per (attack, sigma), the counts of all seeds summed."""

    attack: str
    sigma: float
    learner: str
    detection: Detection

    def to_json(self) -> dict[str, Any]:
        head = {"attack": self.attack, "sigma": self.sigma, "learner": self.learner}
        return {**head, **self.detection.to_json()}

    @classmethod
    def from_json(cls, doc: Any, where: str) -> DetectionRow:
        head = ("attack", "sigma", "learner")
        check_fields(doc, [*head, *(k for k in doc if k not in head)], (), where)
        rest = {k: v for k, v in doc.items() if k not in head}
        return cls(doc["attack"], doc["sigma"], doc["learner"], Detection.from_json(rest, where))


@dataclasses.dataclass(frozen=True)
class OverSeedsRow(JsonRow):
    """One variant per (attack, sigma) over seeds: the mean of the seed means with its 95%
    t-interval over seeds, and their IQM."""

    attack: str
    sigma: float
    learner: str
    seeds: tuple[int, ...]
    seed_means: tuple[float, ...]
    mean: float
    ci95: tuple[float, float]
    iqm: float


@dataclasses.dataclass(frozen=True)
class PairedRow(JsonRow):
    """Variant ``a`` minus ``b`` per (attack, sigma), seed by seed: the mean difference with
    its t-interval."""

    attack: str
    sigma: float
    a: str
    b: str
    seeds: tuple[int, ...]
    differences: tuple[float, ...]
    mean: float
    ci95: tuple[float, float]


@dataclasses.dataclass(frozen=True)
class WorstRow(JsonRow):
    """One variant's worst case over the attacks it faced at one sigma: per seed its lowest
    attack mean (and which attack), then the mean and t-interval over seeds."""

    sigma: float
    learner: str
    seeds: tuple[int, ...]
    seed_worst: tuple[float, ...]
    worst_attack: tuple[str, ...]
    attacks: tuple[str, ...]
    mean: float
    ci95: tuple[float, float]


@dataclasses.dataclass(frozen=True)
class WorstPairedRow(JsonRow):
    """The worst case of ``a`` minus that of ``b`` at one sigma, seed by seed."""

    sigma: float
    a: str
    b: str
    seeds: tuple[int, ...]
    differences: tuple[float, ...]
    mean: float
    ci95: tuple[float, float]


_ROWS: dict[str, type[Any]] = {
    "points": PointRow,
    "detection": DetectionRow,
    "over_seeds": OverSeedsRow,
    "paired": PairedRow,
    "worst_case": WorstRow,
    "worst_paired": WorstPairedRow,
}
"""The tables of ``sweep.json`` and the record of their rows."""


@dataclasses.dataclass(frozen=True)
class SweepResults:
    """Everything a finished sweep's ``sweep.json`` holds: the configuration, a row per
    (point, learner variant), the detection and the statistics over seeds, the wall time and
    the platform; what :func:`harness.sweep.run.run_sweep` returns."""

    config: SweepSettings
    points: tuple[PointRow, ...]
    detection: tuple[DetectionRow, ...]
    over_seeds: tuple[OverSeedsRow, ...]
    paired: tuple[PairedRow, ...]
    worst_case: tuple[WorstRow, ...] | None
    """None: a sweep written before the worst cases (its file has no such table)."""
    worst_paired: tuple[WorstPairedRow, ...] | None
    wall_seconds: float
    platform: Mapping[str, Any]
    """Where it was measured (:func:`harness.reporting.provenance.run_platform`)."""
    resumed_points: int | None = None
    """Points kept from an interrupted run's recording (None: not resumed)."""
    recorded_messages: int | None = None
    """Messages of its recording (None: not recorded)."""
    config_fields: tuple[str, ...] = ()
    """The configuration fields its file holds, in order (empty: every field): a sweep
    written before a field of :data:`CONFIG_ADDED` existed is written back without it."""

    def to_json(self) -> dict[str, Any]:
        """``sweep.json``'s document."""
        values = dataclasses.asdict(self.config)
        doc: dict[str, Any] = {
            "schema_version": SCHEMA_VERSION,
            "config": {k: values[k] for k in self.config_fields or values},
        }
        for name in _ROWS:
            rows = getattr(self, name)
            if rows is not None:
                doc[name] = [r.to_json() for r in rows]
        doc["wall_seconds"] = self.wall_seconds
        doc["platform"] = dict(self.platform)
        for name in ("resumed_points", "recorded_messages"):
            if getattr(self, name) is not None:
                doc[name] = getattr(self, name)
        return doc

    @classmethod
    def from_json(cls, doc: Any, source: str | Path = "sweep.json") -> SweepResults:
        """The results of the document ``doc`` of ``source`` (named in errors): a document
        without ``schema_version``, of another version, or with a field missing is a
        one-line ValueError."""
        where = str(source)
        if not isinstance(doc, dict):
            raise ValueError(f"{where}: not a JSON object")
        if "schema_version" not in doc:
            raise ValueError(
                f"{where}: no schema_version (written before sweep.json had one); this "
                f"version reads schema {SCHEMA_VERSION}"
            )
        version = doc["schema_version"]
        if version != SCHEMA_VERSION:
            raise ValueError(
                f"{where}: sweep.json schema {version!r}; this version reads schema "
                f"{SCHEMA_VERSION}"
            )
        names = ["schema_version", "config", *_ROWS, "wall_seconds", "platform"]
        later = ("worst_case", "worst_paired", "resumed_points", "recorded_messages")
        check_fields(doc, [*names, "resumed_points", "recorded_messages"], later, where)
        config = _config(doc["config"], f"{where}: config")
        every = [f.name for f in dataclasses.fields(SweepSettings)]
        return cls(
            config=config,
            points=_rows(doc, "points", where),
            detection=_rows(doc, "detection", where),
            over_seeds=_rows(doc, "over_seeds", where),
            paired=_rows(doc, "paired", where),
            worst_case=_rows(doc, "worst_case", where),
            worst_paired=_rows(doc, "worst_paired", where),
            wall_seconds=doc["wall_seconds"],
            platform=doc["platform"],
            resumed_points=doc.get("resumed_points"),
            recorded_messages=doc.get("recorded_messages"),
            config_fields=() if list(doc["config"]) == every else tuple(doc["config"]),
        )


def _rows(doc: dict[str, Any], name: str, where: str) -> Any:
    """The rows of the table ``name`` of ``doc`` as records (None: no such table)."""
    if name not in doc:
        return None
    rows = doc[name]
    if not isinstance(rows, list):
        raise ValueError(f"{where}: {name}: not a JSON array")
    record = _ROWS[name]
    return tuple(record.from_json(r, f"{where}: {name}[{k}]") for k, r in enumerate(rows))


def _config(values: Any, where: str) -> SweepSettings:
    names = [f.name for f in dataclasses.fields(SweepSettings)]
    check_fields(values, names, CONFIG_ADDED, where)
    fields: dict[str, Any] = {k: tuple(v) if isinstance(v, list) else v for k, v in values.items()}
    return SweepSettings(**fields)


def load_sweep(path: Path | str) -> SweepResults:
    """The results in the ``sweep.json`` at ``path``; an unreadable file, or one that is not
    such a document, is a one-line ValueError naming it."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"{path}: cannot read: {exc}") from None
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path}: not valid JSON ({exc})") from None
    return SweepResults.from_json(doc, path)

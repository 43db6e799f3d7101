"""The rows of ``lfd-arena bench``: their ids and names, what each measures, its targets,
and the result record of a row (always a ratio ``measured / baseline``)."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Any

__all__ = ["ROWS", "TARGETS", "WHAT", "Check", "empty_row", "make_row", "parse_rows"]

ROWS: dict[str, str] = {
    "1": "frechet",
    "2": "scorer",
    "3": "policy-eval",
    "4": "generation",
    "5": "tournament-cpus",
    "6": "recording",
    "7": "memory",
    "8": "sweep",
    "9": "defended-fit",
    "10": "default-round",
    "scaling": "learner-scaling",
}
"""Row id -> name. ``--only`` accepts either."""


@dataclasses.dataclass
class Check:
    """One target: ``value op limit``."""

    quantity: str
    value: float | None
    op: str
    limit: float

    @property
    def met(self) -> bool | None:
        if self.value is None or not math.isfinite(self.value):
            return None
        return self.value >= self.limit if self.op == ">=" else self.value <= self.limit

    def text(self) -> str:
        return f"{self.quantity} {self.op} {self.limit:g}"

    def to_dict(self) -> dict[str, Any]:
        return {
            "quantity": self.quantity,
            "value": self.value,
            "op": self.op,
            "limit": self.limit,
            "met": self.met,
        }


def make_row(
    rid: str,
    *,
    what: str,
    measured: float,
    baseline: float,
    unit: str,
    measured_label: str,
    baseline_label: str,
    checks: Sequence[Check],
    timed: str,
    details: dict[str, Any] | None = None,
    notes: Sequence[str] = (),
) -> dict[str, Any]:
    """A result row; ``ratio`` is always ``measured / baseline``."""
    ratio = measured / baseline if baseline else math.nan
    mets = [c.met for c in checks]
    met = None if not mets or any(m is None for m in mets) else all(mets)
    return {
        "id": rid,
        "name": ROWS[rid],
        "status": "ok",
        "what": what,
        "measured": float(measured),
        "baseline": float(baseline),
        "unit": unit,
        "measured_label": measured_label,
        "baseline_label": baseline_label,
        "ratio": float(ratio),
        "target": " and ".join(c.text() for c in checks) or "none (reported)",
        "checks": [c.to_dict() for c in checks],
        "met": met,
        "timed": timed,
        "details": details or {},
        "notes": list(notes),
    }


def empty_row(rid: str, status: str, message: str) -> dict[str, Any]:
    return {
        "id": rid,
        "name": ROWS[rid],
        "status": status,
        "what": WHAT.get(rid, ROWS[rid]),
        "measured": None,
        "baseline": None,
        "unit": "",
        "measured_label": "",
        "baseline_label": "",
        "ratio": None,
        "target": TARGETS.get(rid, ""),
        "checks": [],
        "met": None,
        "timed": "",
        "details": {},
        "notes": [message],
    }


WHAT = {
    "1": "average-Fréchet kernel, 8-D curves of 50 states",
    "2": "the scorer: score() of demonstrations x 5 partitions vs the trusted set T_C",
    "3": "policy evaluation: learned chained policy acting",
    "4": "clean-trajectory generation with the heuristic expert",
    "5": "tournament throughput, 2 CPUs vs 1 CPU",
    "6": "tournament with full MCAP recording vs recording off",
    "7": "peak memory of the tournament, Ray workers included",
    "8": "paper-scale sweep wall time",
    "9": "one defended fit at paper scale vs plain behaviour cloning",
    "10": "tournament round rate at the default config vs the earlier default",
}
TARGETS = {
    "1": "ratio >= 1000 and ns/cell (1 thread) <= 1.5",
    "2": "paper-scale seconds (2 cores) <= 30",
    "3": "ratio >= 0.5",
    "4": "ratio >= 0.8",
    "5": "ratio >= 1.7 and CPU-s per round (2 CPUs) <= 0.8",
    "6": "ratio <= 1.1",
    "7": "peak GiB <= 4",
    "8": "minutes <= 30",
    "9": "seconds (2 threads) <= 5",
    "10": "",
}


def parse_rows(text: str | Sequence[str] | None) -> list[str]:
    """Row ids from ``"1,3,scaling"`` / names; None -> every row. Unknown names are an error."""
    if text is None:
        return list(ROWS)
    items = text.replace(",", " ").split() if isinstance(text, str) else [str(x) for x in text]
    by_name = {v: k for k, v in ROWS.items()}
    by_name["scal"] = "scaling"
    out: list[str] = []
    for it in items:
        key = it.strip().lower()
        rid = key if key in ROWS else by_name.get(key)
        if rid is None:
            raise ValueError(
                f"unknown bench row {it!r}; choose from "
                + ", ".join(f"{k} ({v})" for k, v in ROWS.items())
            )
        if rid not in out:
            out.append(rid)
    if not out:
        raise ValueError("--only needs at least one row")
    return sorted(out, key=lambda r: (r == "scaling", int(r) if r.isdigit() else 0))

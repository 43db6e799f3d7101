"""The paper's reported results that the sweep reproduces: its Table 1 and sigma grid."""

from __future__ import annotations

__all__ = ["PAPER_SIGMAS", "PAPER_TABLE1"]

PAPER_TABLE1: dict[float, tuple[float, float, float, float, float]] = {
    0.0: (255.442, 59.684, 269.892, 321.466, 4.208),
    0.09: (249.317, 72.815, 273.523, 317.399, -24.531),
    0.27: (223.216, 108.883, 269.182, 319.449, -205.077),
    0.36: (12.594, 116.8456, 10.6957, 307.636, -348.0903),
    0.54: (-223.1203, 152.946, -197.742, 47.818, -645.412),
    0.81: (-492.673, 199.096, -569.918, 55.339, -773.953),
}
"""The paper's Table 1: sigma -> (average, std, median, max, min)."""

PAPER_SIGMAS: tuple[float, ...] = tuple(PAPER_TABLE1)
"""The adversarial strengths sigma_adv of Table 1 (0 = clean)."""

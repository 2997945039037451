"""Summary statistics of an evaluation: the Wilson score interval and the failure breakdown."""

from __future__ import annotations

import math
from collections import Counter

#: Two-sided 95 % normal quantile.
Z95 = 1.959963984540054


def wilson(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion; ``(0.0, 1.0)`` when ``n == 0``.

    Unlike the normal approximation it stays inside [0, 1] and is sensible at 0 % and 100 %:
    ``wilson(20, 20)`` is about (0.839, 1.0).
    """
    if n <= 0:
        return (0.0, 1.0)
    if not 0 <= successes <= n:
        raise ValueError(f"successes must be in [0, {n}] (got {successes})")
    phat = successes / n
    z2 = z * z
    denom = 1.0 + z2 / n
    centre = (phat + z2 / (2 * n)) / denom
    half = (z / denom) * math.sqrt(phat * (1 - phat) / n + z2 / (4 * n * n))
    return (max(0.0, centre - half), min(1.0, centre + half))


def failures_by_reason(rows: list[dict]) -> dict[str, int]:
    """Count of failed episodes per reason code, most frequent first (ties by name)."""
    counts = Counter(r["reason"] or "FAILURE" for r in rows if not r["success"])
    return dict(sorted(counts.items(), key=lambda kv: (-kv[1], kv[0])))


def failure_seeds(rows: list[dict]) -> dict[str, list[int]]:
    """Seeds of the failed episodes per reason code, in the order of :func:`failures_by_reason`."""
    out: dict[str, list[int]] = {k: [] for k in failures_by_reason(rows)}
    for r in rows:
        if not r["success"]:
            out[r["reason"] or "FAILURE"].append(r["seed"])
    return out

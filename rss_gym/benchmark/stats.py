"""Confidence intervals for success rates: the Wilson score interval and Newcombe's interval for a difference."""

from __future__ import annotations

import math


def wilson(successes: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """Wilson score interval of the proportion ``successes / n`` (``(0, 1)`` when there is no episode).

    >>> [round(x, 3) for x in wilson(5, 10)]
    [0.237, 0.763]
    >>> [round(x, 3) for x in wilson(0, 10)]
    [0.0, 0.278]
    >>> [round(x, 3) for x in wilson(10, 10)]
    [0.722, 1.0]
    >>> wilson(0, 0)
    (0.0, 1.0)
    """
    if n == 0:
        return 0.0, 1.0
    p = successes / n
    denominator = 1 + z * z / n
    center = (p + z * z / (2 * n)) / denominator
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denominator
    return max(0.0, center - half), min(1.0, center + half)


def newcombe_diff(s1: int, n1: int, s2: int, n2: int, z: float = 1.96) -> tuple[float, float]:
    """Newcombe's hybrid score interval of ``s1 / n1 - s2 / n2``, built from the two Wilson intervals.

    Method 10 of Newcombe (1998), whose examples it reproduces:

    >>> [round(x, 4) for x in newcombe_diff(56, 70, 48, 80)]
    [0.0524, 0.3339]
    >>> [round(x, 4) for x in newcombe_diff(9, 10, 3, 10)]
    [0.1705, 0.809]
    >>> newcombe_diff(1, 2, 0, 0)
    (-1.0, 1.0)
    """
    if n1 == 0 or n2 == 0:
        return -1.0, 1.0
    p1, p2 = s1 / n1, s2 / n2
    low1, high1 = wilson(s1, n1, z)
    low2, high2 = wilson(s2, n2, z)
    difference = p1 - p2
    low = difference - math.sqrt((p1 - low1) ** 2 + (high2 - p2) ** 2)
    high = difference + math.sqrt((high1 - p1) ** 2 + (p2 - low2) ** 2)
    return max(-1.0, low), min(1.0, high)

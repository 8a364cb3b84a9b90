"""Statistics shared by the campaign and the slip study: the Wilson score interval.

A neutral module under both, so that neither imports the other for it.
"""

from __future__ import annotations

import math

#: The interval's value when there are no trials: undefined (NaN, NaN).
UNDEFINED = (math.nan, math.nan)


def wilson_interval(successes: int, n: int, z: float = 1.96, *,
                    empty: tuple[float, float] = UNDEFINED) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion.

    Unlike the normal (Wald) interval it stays inside [0, 1] and does not collapse to a point
    at 0 or n successes, which matters for sensitivities near 100 % on few slips.

    Args:
        successes: number of successes, ``0 <= successes <= n``.
        n: number of trials.
        z: the standard-normal quantile (1.96: a two-sided 95 % interval).
        empty: what ``n == 0`` gives: NaN by default (a metric over an empty subset); the
            campaign passes (0, 1), the interval's limit as ``n`` goes to 0 (nothing is known).

    Returns:
        ``(low, high)``; ``empty`` when ``n == 0``. For 8 of 10: (0.490, 0.943).

    Raises:
        ValueError: ``successes`` outside ``[0, n]``, negative ``n`` or ``z <= 0``.
    """
    if n < 0 or not 0 <= successes <= n:
        raise ValueError(f"need 0 <= successes <= n, got successes={successes}, n={n}")
    if not z > 0:
        raise ValueError(f"z must be > 0, got {z}")
    if n == 0:
        return empty
    p = successes / n
    z2 = z * z
    denominator = 1.0 + z2 / n
    center = (p + z2 / (2 * n)) / denominator
    half = z * math.sqrt(p * (1.0 - p) / n + z2 / (4 * n * n)) / denominator
    # at 0 or n successes one end is the proportion itself, up to rounding: pin it there
    low = 0.0 if successes == 0 else max(0.0, center - half)
    high = 1.0 if successes == n else min(1.0, center + half)
    return (low, high)

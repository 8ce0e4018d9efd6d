"""A user seed as the prime seeds LIGGGHTS wants, one to one over 0..MAX_SEED."""

from __future__ import annotations

from .spec import MAX_SEED, SCENE_INT_RANGES


def _is_prime(n: int) -> bool:
    """Deterministic Miller-Rabin, exact for n < 3,215,031,751 (bases 2, 3, 5, 7)."""
    if n < 2:
        return False
    for p in (2, 3, 5, 7):
        if n % p == 0:
            return n == p
    d, r = n - 1, 0
    while d % 2 == 0:
        d, r = d // 2, r + 1
    for a in (2, 3, 5, 7):
        x = pow(a, d, n)
        if x in (1, n - 1):
            continue
        for _ in range(r - 1):
            x = x * x % n
            if x == n - 1:
                break
        else:
            return False
    return True


SEED_PRIMES = 12  # LIGGGHTS seeds a run may use (insertion, distribution, one per grain size, ...)
_PRIME_WINDOW = 300  # > 292, the largest gap between consecutive primes below 2^31: every window holds a prime


def primes_for(seed: int, count: int = SEED_PRIMES) -> tuple[int, ...]:
    """The LIGGGHTS seeds (primes > 10000, below 2^31) of a user seed: the k-th is the first prime of window
    ``12 seed + k`` of 300 integers above 10007.  Windows never overlap and each holds a prime, so no two
    (seed, k) give the same prime: seeds map one to one onto beds over ``0..MAX_SEED``."""
    if not (isinstance(seed, int) and 0 <= seed <= MAX_SEED) or not 0 < count <= SEED_PRIMES:
        raise ValueError(f"seed {seed!r} outside 0..{MAX_SEED} (or count {count} outside 1..{SEED_PRIMES})")
    out = []
    for k in range(count):
        n = 10007 + (seed * SEED_PRIMES + k) * _PRIME_WINDOW
        while not _is_prime(n):
            n += 1
        out.append(n)
    return tuple(out)


# The particle templates of a distribution take the bed's primes from TEMPLATE_FIRST on, one a size bin (a template
# of constant radius draws nothing: its seed has only to differ from the other seeds of its distribution, as LIGGGHTS
# requires).  Where those would run past the bed's primes or meet a zone's insertion or distribution seed (a third
# or fourth zone, or ten bins and more), they take FIXED_TEMPLATE_PRIMES instead: primes above every user seed's
# windows, so never any of a bed's own.
TEMPLATE_FIRST = 3
MAX_BINS = SCENE_INT_RANGES["n_size_bins"][1]


def _primes_from(n: int, count: int) -> tuple[int, ...]:
    out = []
    while len(out) < count:
        if _is_prime(n):
            out.append(n)
        n += 1
    return tuple(out)


FIXED_TEMPLATE_PRIMES = _primes_from(10007 + (MAX_SEED + 1) * SEED_PRIMES * _PRIME_WINDOW, MAX_BINS)


def template_seeds(seeds, n_bins: int, reserved=()) -> tuple[int, ...]:
    """The LIGGGHTS seeds of a distribution's ``n_bins`` particle templates: the bed's ``seeds[TEMPLATE_FIRST:]``,
    or FIXED_TEMPLATE_PRIMES where those run out or meet one of ``reserved`` (its insertion and distribution
    seeds)."""
    if not 0 < n_bins <= MAX_BINS:
        raise ValueError(f"{n_bins} size bins: a distribution holds 1 to {MAX_BINS}")
    own = tuple(seeds[TEMPLATE_FIRST:TEMPLATE_FIRST + n_bins])
    if len(own) == n_bins and not set(own) & set(reserved):
        return own
    return FIXED_TEMPLATE_PRIMES[:n_bins]

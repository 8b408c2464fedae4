"""The policy laboratory: Push-T demonstrations, diffusion-policy training and the none / vanilla /
DISCO evaluation (functions the CLI calls: ``disco data generate --env pusht``, ``disco train --env
pusht``, ``disco eval pusht``).

Seeds: every Push-T start is drawn from its own integer seed; the three ranges below never overlap,
so no start used for training or for a choice (validation) is ever a test start.
"""
#: [start, stop) of the env seeds of each split
SEED_RANGES = {"train": (0, 100_000), "validation": (100_000, 200_000), "test": (200_000, 300_000)}


def split_seeds(split: str, n: int, offset: int = 0) -> list:
    """The first n seeds of a split (after ``offset``); ValueError for an unknown split or too many."""
    if split not in SEED_RANGES:
        raise ValueError(f"split: {split!r} is not one of {tuple(SEED_RANGES)}")
    lo, hi = SEED_RANGES[split]
    if n < 0 or offset < 0 or lo + offset + n > hi:
        raise ValueError(f"n: {n} seeds from offset {offset} do not fit the {split} range {lo}..{hi}")
    return list(range(lo + offset, lo + offset + n))

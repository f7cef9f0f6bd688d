"""Random draws of vehicles, block by block: the one rule the fleet, its activity and its leaks
share, so that a vehicle's draws depend only on the seed, a key and its index.

Each draw namespace has its own spawn key (the fleet's attributes: ``(group,)``; activity,
leaks and model years their own constants), so adding one kind of draw never shifts another.
"""

from __future__ import annotations

import numpy as np

#: Vehicles per block of draws: ``SeedSequence(seed, spawn_key=(*key, block))`` draws one block.
SAMPLING_BLOCK = 65_536


def block_draws(seed: int, key: tuple, start: int, stop: int, draw) -> np.ndarray:
    """Random draws for vehicles ``start..stop``, made block by block so that a vehicle's draws
    depend only on the seed, ``key`` and its index, never on the chunking.

    ``draw(rng, n)`` makes the draws of one block of ``n`` = :data:`SAMPLING_BLOCK` vehicles
    (first axis: vehicles) from ``SeedSequence(seed, spawn_key=(*key, block))``.
    """
    first, last = start // SAMPLING_BLOCK, (stop - 1) // SAMPLING_BLOCK
    blocks = [draw(np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(*key, b))),
                   SAMPLING_BLOCK) for b in range(first, last + 1)]
    return np.concatenate(blocks)[start - first * SAMPLING_BLOCK: stop - first * SAMPLING_BLOCK]

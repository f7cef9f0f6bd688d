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

    ``draw(rng, n)`` makes the draws of a block's first ``n`` vehicles (first axis: vehicles)
    from ``SeedSequence(seed, spawn_key=(*key, block))``, and must be one call of a Generator
    method that fills its array in order (``random``, ``standard_normal``), so that its draws
    for n vehicles are the first n of a whole block's (tests/test_fleet.py): the last block is
    drawn only as far as ``stop``, not for all :data:`SAMPLING_BLOCK` of its vehicles (a
    MOVES fleet's small groups drew whole blocks, most of them thrown away).
    """
    first, last = start // SAMPLING_BLOCK, (stop - 1) // SAMPLING_BLOCK
    blocks = [draw(np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(*key, b))),
                   SAMPLING_BLOCK if b < last else stop - b * SAMPLING_BLOCK)
              for b in range(first, last + 1)]
    return np.concatenate(blocks)[start - first * SAMPLING_BLOCK:]

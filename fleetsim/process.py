"""The process's plumbing, kept out of the science: what changes speed and nothing else.

Three switches, each restored on the way out (so a caller from Python keeps its own settings):

* :func:`imports_without_collector`: the command's heavy imports without the garbage collector,
  then what they made frozen out of its reach (:func:`gc.freeze`);
* :func:`fewer_young_collections`: a larger youngest generation while a SimPy loop runs (the
  ``agents`` stepper).

And three that are not restored, for the ``fleetsim`` command's own process only:
:func:`keep_freed_memory` (glibc's malloc keeps the arrays a chunk frees for the next one),
:func:`plain_pages_by_default` (NumPy's transparent-huge-page advice off, through NumPy's
documented ``NUMPY_MADVISE_HUGEPAGE``) and :func:`arrow_on_malloc` (PyArrow's buffers from the
same malloc, through PyArrow's documented ``ARROW_DEFAULT_MEMORY_POOL``).

The worker processes live in :mod:`fleetsim.concurrency` and the native thread pools' settings in
:mod:`fleetsim.threads`. This module loads no NumPy. What
each switch measured is in ``benchmarks/README.md``.
"""

from __future__ import annotations

import gc
import os
from contextlib import contextmanager

#: NumPy's documented switch for its huge-page advice, read once, when NumPy loads.
PLAIN_PAGES = {"NUMPY_MADVISE_HUGEPAGE": "0"}


def plain_pages_by_default(environ=os.environ) -> None:
    """Turn NumPy's transparent-huge-page advice off unless the user set it, before NumPy loads.

    NumPy advises Linux to back every array of 4 MB and more with huge pages (``madvise``).
    Where the kernel compacts memory to find a huge page on the first touch
    (``transparent_hugepage/defrag`` = ``madvise``, as on the machine of ``benchmarks/``),
    filling a fresh array is several times slower, and a run fills a fresh array for every
    column of every chunk's rows. Only where memory comes from changes; no number does. The
    ``fleetsim`` command calls it for itself (:func:`fleetsim.cli.console`); Python code that
    imports fleetsim keeps its own setting.
    """
    for name, value in PLAIN_PAGES.items():
        environ.setdefault(name, value)


#: PyArrow's documented choice of its memory pool, read once, when PyArrow loads.
ARROW_POOL = {"ARROW_DEFAULT_MEMORY_POOL": "system"}


def arrow_on_malloc(environ=os.environ) -> None:
    """Give PyArrow the C library's malloc for its buffers unless the user chose a pool, before
    PyArrow loads.

    PyArrow's own pool (mimalloc) keeps what each chunk's rows freed beside malloc's heap; on
    malloc, which the command keeps from giving freed memory back (:func:`keep_freed_memory`),
    the rows reuse the one heap: a lower peak and less time (both measured in
    benchmarks/README.md). Only where memory comes from changes; no number does. The
    ``fleetsim`` command calls it for itself (:func:`fleetsim.cli.console`); Python code that
    imports fleetsim keeps its own pool.
    """
    for name, value in ARROW_POOL.items():
        environ.setdefault(name, value)


#: glibc's mallopt parameters (malloc.h): M_TRIM_THRESHOLD, M_MMAP_THRESHOLD, M_ARENA_MAX.
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD, _M_ARENA_MAX = -1, -3, -8
#: Arrays up to this size [bytes] come from malloc's heap, not a mapping of their own
#: (glibc's largest allowed on 64-bit); freed memory goes back to the system past the trim
#: size only.
MMAP_THRESHOLD_BYTES = 32 * 1024 * 1024
TRIM_THRESHOLD_BYTES = 1024 * 1024 * 1024
#: Every thread allocates from the one heap (glibc's default gives each thread an arena of its
#: own, made of mappings of at most 64 MB that go back to the system as they empty: the chunk
#: builders' and the writer's arrays were faulted in afresh chunk after chunk).
ARENAS = 1


def keep_freed_memory() -> bool:
    """Ask glibc's malloc to keep the memory a chunk frees for the next chunk's arrays.

    By default an array of more than 128 kB to a few MB gets pages of its own and gives them
    back when freed, so every chunk's trips, draws and masks were faulted in afresh, in the
    kernel. Heap memory is reused without faulting; the price is a higher peak memory (both
    measured in benchmarks/README.md). Process-wide
    and not undone, so only the ``fleetsim`` command calls it (:func:`fleetsim.cli.console`);
    returns False, changing nothing, where the C library has no ``mallopt`` (not glibc).
    """
    import ctypes

    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError, TypeError):  # no such symbol; Windows has no CDLL(None)
        return False
    mallopt.argtypes, mallopt.restype = (ctypes.c_int, ctypes.c_int), ctypes.c_int
    return bool(mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD_BYTES)
                and mallopt(_M_TRIM_THRESHOLD, TRIM_THRESHOLD_BYTES)
                and mallopt(_M_ARENA_MAX, ARENAS))


@contextmanager
def imports_without_collector(owned: bool = True):
    """Import without the garbage collector, then freeze what the imports made.

    The imports make some 10^5 long-lived objects and little garbage; collecting during them
    is wasted, and the full collections a run's allocations trigger later would walk them all.
    Those objects live as long as the process anyway. Only where the caller ``owned`` the
    process (the ``fleetsim`` command); otherwise nothing changes.
    """
    if not owned:
        yield
        return
    gc.disable()
    try:
        yield
    finally:
        gc.freeze()
        gc.enable()


#: Allocations between the collector's youngest-generation passes while the agents run.
YOUNG_THRESHOLD = 20_000


@contextmanager
def fewer_young_collections():
    """Let the collector's youngest generation grow to :data:`YOUNG_THRESHOLD` objects (from
    Python's 700) while the SimPy loop runs, then restore the thresholds. Every hour of every
    agent allocates small objects (the callback SimPy registers on the hour's event, the
    canister functions' result tuples and floats); those die young by reference counting, yet
    they would trigger a collection every 700 allocations. The setting is the process's,
    restored on the way out.
    """
    before = gc.get_threshold()
    gc.set_threshold(max(before[0], YOUNG_THRESHOLD), *before[1:])
    try:
        yield
    finally:
        gc.set_threshold(*before)

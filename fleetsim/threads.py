"""Native thread pools (BLAS, OpenMP) held to one thread in the processes fleetsim owns.

OpenBLAS starts a pool thread when it loads, and that thread spins for about a tenth of a
second before it sleeps (NumPy's and SciPy's each), then again after every call it joins. A
run's BLAS calls are small (the fits' SVDs of a few hundred rows, dot products of a chunk's
columns); its parallelism is its own threads (building the next chunk, writing Parquet) and the
figure process, which the spinning takes CPU from (benchmarks/README.md). The libraries read
these settings once, when they load, so they are set before NumPy is imported: by the
``fleetsim`` command (:func:`fleetsim.cli.console`) for itself, and for the figure process it
starts. Python code that imports fleetsim keeps its own settings.

"""

from __future__ import annotations

import os

#: Read by OpenBLAS, OpenMP runtimes and MKL when they load.
ONE_THREAD = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


def one_thread_by_default(environ=os.environ) -> None:
    """Set :data:`ONE_THREAD` in ``environ`` where the user has not set them."""
    for name, value in ONE_THREAD.items():
        environ.setdefault(name, value)

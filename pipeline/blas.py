"""One BLAS thread for the whole process, unless the user chose a number.

Mimika's matrix products are small (a pose is the 53 ARKit weights times the targets' few
thousand control point deltas, a tessellation a basis matrix times a control net), and a
second BLAS thread gains nothing on them. OpenBLAS's worker threads spin for a while after
every call before they sleep, and a frame calls BLAS every few milliseconds, so they never
sleep: measured on 2 cores, they took a third of the main job's CPU from the rasterizer
threads and the encoder (the job 12.3 s -> 9.9 s with one thread).
"""

from __future__ import annotations

import functools
import os

from threadpoolctl import threadpool_limits

CHOSEN_BY_USER = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


@functools.cache
def limit_blas_threads() -> None:
    """Set the BLAS libraries loaded in this process to one thread (once: it scans them all)."""
    if not any(os.environ.get(name) for name in CHOSEN_BY_USER):
        threadpool_limits(limits=1, user_api="blas")

"""Work items over processes: one process, or a fork pool whose workers initialise once.

Each worker builds its heavy state (a Drake diagram, a verifier) once in ``initializer`` and
keeps it in a module-level dict of the caller; ``run(item)`` then uses it for every item.
"""

from __future__ import annotations

import os


def default_workers() -> int:
    """Worker processes: the cores available to this process."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - non-Linux
        return max(1, os.cpu_count() or 1)


def run_in_workers(
    run, items, initializer, initargs, n_workers: int, progress: tuple[str, str] | None = None
):
    """Yield ``run(item)`` for every item: in this process (``initializer(*initargs)`` called
    once) when ``n_workers`` is 1, in item order; else from a fork pool of ``n_workers``
    processes, each initialised once, in completion order.

    progress: (description, unit) of a tqdm bar on standard error, or None for no bar.
    """
    bar = None
    if progress is not None:
        from tqdm import tqdm  # only with a progress bar

        bar = tqdm(total=len(items), desc=progress[0], unit=progress[1], leave=False)
    try:
        if n_workers == 1:
            initializer(*initargs)
            results = map(run, items)
            for result in results:
                yield result
                if bar:
                    bar.update()
            return
        import multiprocessing as mp  # only for a pool

        with mp.get_context("fork").Pool(n_workers, initializer=initializer, initargs=initargs) as pool:
            for result in pool.imap_unordered(run, items, chunksize=1):
                yield result
                if bar:
                    bar.update()
    finally:
        if bar:
            bar.close()

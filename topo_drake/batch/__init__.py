"""Grasp datasets at scale: ``topo-drake batch`` over many objects on Ray.

``inputs`` turns INPUTS into object jobs, ``tasks`` is the work on a worker (per object run
and per start pose), ``runner`` the driver (Ray, scheduling, resume, interrupts),
``dataset`` the Parquet tables on disk (``read_dataset(DIR)`` reads them), ``rows`` their
rows, ``progress`` the display, ``command`` the CLI sub-command. Ray and pyarrow are
imported by the modules that need them.
"""


def read_dataset(root):
    """(objects, hypotheses) pyarrow tables of the batch dataset at ``root``."""
    from topo_drake.batch.dataset import read_dataset as read

    return read(root)

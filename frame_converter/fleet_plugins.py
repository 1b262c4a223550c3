"""The Dask worker plugin of convert_bag's LocalCluster (fleet.py), apart: it imports Dask.

fleet.py imports Dask only when a run goes on it; a run it converts in its own process
does not pay for the import.
"""

from __future__ import annotations

import signal
from typing import Any

from distributed import WorkerPlugin

__all__ = ['IgnoreInterrupt']


class IgnoreInterrupt(WorkerPlugin):
    """The local cluster's workers ignore SIGINT; convert_bag stops them, closing the cluster.

    Ctrl-C on a terminal signals its whole process group, the workers too.
    """

    def setup(self, worker: Any) -> None:
        """Ignore SIGINT in the worker process (plugins are set up in its main thread)."""
        signal.signal(signal.SIGINT, signal.SIG_IGN)

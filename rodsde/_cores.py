"""Local sweep workers, each on its own share of the machine's cores (Linux)."""

import contextlib
import os

from distributed import WorkerPlugin


__all__ = ["CoreShare"]


class CoreShare(WorkerPlugin):
    """Keeps local worker `name` (0 ... workers - 1) on its own share of this machine's
    cores: cores i, i + workers, ... (one each with the default one worker per core; all
    of them for a single worker). Every thread of the worker is moved, and the threads
    it starts later (XLA's among them) inherit the share.

    Measured on 2 cores (a jitted loop of drifts at N = 30, two processes at once):
    unpinned, each process's XLA:CPU threads spread over both cores and the two take
    1.8x as long as one alone (0.74 against 0.40 s); each on its own core, they take as
    long as one alone (0.40 s)."""

    name = "rodsde-core-share"

    def __init__(self, workers: int):
        self.workers = workers
        self.cores = sorted(os.sched_getaffinity(0))  # the client's, on the same machine

    def setup(self, worker):
        cores = self.cores
        if not isinstance(worker.name, int):  # not one of LocalCluster's numbered workers
            return
        i = worker.name
        if self.workers <= len(cores):
            share = set(cores[i % self.workers :: self.workers])
        else:
            share = {cores[i % len(cores)]}
        for tid in os.listdir("/proc/self/task"):
            with contextlib.suppress(OSError):  # a thread that has ended meanwhile
                os.sched_setaffinity(int(tid), share)

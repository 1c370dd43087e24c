"""How a run is carried out, as one value: where and on how many workers, which device, how many
torch threads, whether stores are verified. None of it changes what is computed, apart from
``threads`` (torch's reductions, hence trained weights, depend on the thread count)."""

from __future__ import annotations

from dataclasses import dataclass

from darkdrawer.cluster import check_executor
from darkdrawer.devices import check_device

TORCH_THREADS = 2  # the default torch intra-op threads of every stage that trains or embeds


@dataclass(frozen=True)
class RunOptions:
    """The run-time options that travel from the command line to every stage, unchanged."""

    workers: int | None = None
    """Parallel workers (count); None: every core (generate), this process (drawer), Ray's CPUs."""
    executor: str = "local"
    """Where the workers run: "local" (this machine) or "ray" (a Ray cluster), cluster.EXECUTORS."""
    address: str | None = None
    """The Ray cluster: "auto", "HOST:6379" or "ray://HOST:10001"; None: start a local Ray."""
    device: str = "auto"
    """Where networks and Warp physics run: "auto" (CUDA when there is one), "cpu" or "cuda"."""
    threads: int = TORCH_THREADS
    """torch intra-op threads (count); trained weights are deterministic per seed and count."""
    verify: bool = True
    """Check each store's chunk checksums before reading it (a warning says when not)."""

    @property
    def local_workers(self) -> int | None:
        """The worker processes of work that always runs on this machine (a folder's convex
        decomposition): ``workers`` here, every core when the workers are a Ray cluster's."""
        return self.workers if self.executor == "local" else None

    def validate(self) -> None:
        """Raise ValueError naming the first bad field."""
        if self.workers is not None and self.workers < 1:
            raise ValueError(f"workers must be >= 1, got {self.workers}")
        check_executor(self.executor)
        check_device(self.device)
        if self.threads < 1:
            raise ValueError(f"threads must be >= 1, got {self.threads}")


LOCAL = RunOptions()  # the default of the data and learning stages: every core here
IN_PROCESS = RunOptions(workers=1, device="cpu")  # the drawer stages' default: this process

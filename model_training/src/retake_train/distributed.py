"""Data-parallel training under ``torchrun`` (PyTorch DDP): process group, data split, syncs.

``torchrun --nproc_per_node N -m retake_train train ...`` (what ``retake train --nproc N``
starts) sets ``WORLD_SIZE``, ``RANK`` and ``LOCAL_RANK``; with ``WORLD_SIZE > 1`` the trainer
joins a process group (NCCL on CUDA, gloo on CPU) and wraps its networks in
DistributedDataParallel. The preset's ``batch_size`` stays the *global* batch: every rank takes
its ``batch_size / N`` share of each batch one process would draw (:class:`RankShard`, from the
same seeded permutation), and DDP averages the gradients, so N processes take the steps one
process would (up to float rounding). Losses are logged as the mean over ranks. Only rank 0
prints events, validates, checkpoints and exports. Without torchrun nothing here changes the
single-process run.
"""

from __future__ import annotations

import os
import sys
import threading
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass

import torch
import torch.distributed as dist
from torch import Tensor
from torch.utils.data import Sampler


@dataclass(frozen=True)
class DistInfo:
    """This process's place in the run (rank 0 of 1 without torchrun)."""

    rank: int = 0
    world: int = 1
    local_rank: int = 0
    local_world: int = 1

    @property
    def main(self) -> bool:
        """Rank 0: the one process that prints events and writes files."""
        return self.rank == 0


def dist_info() -> DistInfo:
    """The torchrun environment of this process."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    return DistInfo(rank=int(os.environ.get("RANK", "0")), world=world,
                    local_rank=int(os.environ.get("LOCAL_RANK", "0")),
                    local_world=int(os.environ.get("LOCAL_WORLD_SIZE", str(world))))


def init_distributed(device_arg: str) -> tuple[DistInfo, torch.device]:
    """Pick the device (``cuda:LOCAL_RANK`` or cpu), share the CPU cores among the local
    ranks and, with ``WORLD_SIZE > 1``, join the process group."""
    dd = dist_info()
    if device_arg not in ("auto", "cpu", "cuda"):
        raise ValueError(f"--device {device_arg!r}: expected auto, cpu or cuda")
    use_cuda = device_arg == "cuda" or (device_arg == "auto" and torch.cuda.is_available())
    if use_cuda and not torch.cuda.is_available():
        raise ValueError("--device cuda: no CUDA device is available")
    if use_cuda and dd.local_rank >= torch.cuda.device_count():
        raise ValueError(f"{dd.local_world} processes per node but only "
                         f"{torch.cuda.device_count()} CUDA devices (give --nproc at most that)")
    device = torch.device(f"cuda:{dd.local_rank}" if use_cuda else "cpu")
    if use_cuda:
        torch.cuda.set_device(device)
    if dd.world > 1:
        _exit_with_launcher()
        if not dist.is_initialized():
            dist.init_process_group(backend="nccl" if use_cuda else "gloo")
    threads_share = 1 if use_cuda else dd.local_world
    torch.set_num_threads(max(1, (os.cpu_count() or 1) // threads_share))
    torch.set_flush_denormal(True)  # tiny activations early in training are slow on x86 CPUs
    return dd, device


def finish_distributed(dd: DistInfo) -> None:
    """Leave the process group (no-op for a single process)."""
    if dd.world > 1 and dist.is_initialized():
        dist.destroy_process_group()


def _exit_with_launcher(poll_s: float = 1.0) -> None:
    """torchrun starts each rank in its own session; killed (the engine's cancel), it cannot
    stop them. A daemon thread ends this rank when its parent, the launcher, is gone."""
    parent = os.getppid()

    def watch() -> None:
        while True:
            time.sleep(poll_s)
            if os.getppid() != parent:
                print(f"retake_train: rank {dist_info().rank}: the launcher is gone, stopping",
                      file=sys.stderr, flush=True)
                os._exit(1)

    threading.Thread(target=watch, name="retake-parent-watch", daemon=True).start()


def per_rank_batch(global_batch: int, dd: DistInfo) -> int:
    """Windows per rank: ``global_batch / world``; a clear error unless it divides evenly."""
    if global_batch % dd.world != 0:
        raise ValueError(f"batch size {global_batch} cannot be split evenly over {dd.world} "
                         f"processes: use a number of processes that divides it (or "
                         f"--batch-size a multiple of {dd.world})")
    return global_batch // dd.world


class RankShard(Sampler[int]):
    """Rank ``rank``'s contiguous ``1/world`` share of every full batch of ``global_batch``
    indices drawn from ``base`` (one process's sampler, seeded the same on every rank); the
    last, incomplete batch is dropped, as one process's ``drop_last`` loader does."""

    def __init__(self, base: Sampler[int], global_batch: int, rank: int, world: int) -> None:
        if global_batch % world != 0:
            raise ValueError(f"batch {global_batch} is not divisible by {world} processes")
        self.base, self.global_batch, self.rank, self.world = base, global_batch, rank, world
        self.per_rank = global_batch // world

    def __iter__(self) -> Iterator[int]:
        batch: list[int] = []
        lo, hi = self.rank * self.per_rank, (self.rank + 1) * self.per_rank
        for i in self.base:
            batch.append(i)
            if len(batch) == self.global_batch:
                yield from batch[lo:hi]
                batch = []

    def __len__(self) -> int:
        return len(self.base) // self.global_batch * self.per_rank  # type: ignore[arg-type]


def mean_over_ranks(values: Sequence[Tensor], dd: DistInfo, device: torch.device) -> list[float]:
    """The scalars averaged over all ranks (every rank must call this at the same step)."""
    local = [float(v.detach()) for v in values]
    if dd.world == 1:
        return local
    t = torch.tensor(local, dtype=torch.float64, device=device)
    dist.all_reduce(t)
    return [float(v) / dd.world for v in t.tolist()]


def rank0_decides(flag: bool, dd: DistInfo, device: torch.device) -> bool:
    """Rank 0's ``flag`` on every rank (its clock decides when to stop)."""
    if dd.world == 1:
        return flag
    t = torch.tensor([1 if flag else 0], device=device)
    dist.broadcast(t, 0)
    return bool(t.item())


def barrier(dd: DistInfo) -> None:
    """Wait for every rank (no-op for a single process)."""
    if dd.world > 1:
        dist.barrier()

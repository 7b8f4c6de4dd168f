"""Multi-process training under torchrun: DistributedDataParallel with the gloo backend (CPU).

    torchrun --standalone --nproc_per_node 2 -m training.ddp --out model.onnx --seed 0 [train options]

Every rank builds the same data (seeded), draws its own batches, and DDP averages the gradients, so N
processes train one model on N times the batches per step; rank 0 writes the model and the log.
``emoglove train --nproc N`` launches this for you.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys

import torch.distributed as dist

from training.options import add_train_arguments
from training.train import train_from_args


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m training.ddp", description=__doc__.splitlines()[0])
    add_train_arguments(parser)
    args = parser.parse_args(argv)
    dist.init_process_group("gloo")
    try:
        rank = dist.get_rank()
        args.quiet = args.quiet or rank != 0
        outcome = train_from_args(args)
        dist.barrier()
        if outcome is not None:
            print(f"wrote {outcome.model} ({outcome.seconds:.1f} s, {dist.get_world_size()} processes)")
    finally:
        dist.destroy_process_group()
    return 0


def launch(nproc: int, argv: list[str]) -> int:
    """Run :func:`main` in ``nproc`` processes with torch.distributed.run (torchrun); its exit code."""
    cmd = [sys.executable, "-m", "torch.distributed.run", "--standalone", f"--nproc_per_node={nproc}",
           "-m", "training.ddp", *argv]
    env = dict(os.environ)
    env.setdefault("OMP_NUM_THREADS", "1")
    return subprocess.call(cmd, env=env)


if __name__ == "__main__":
    sys.exit(main())

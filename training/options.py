"""Command-line options of training (torch-free, so `emoglove --help` stays fast without the train extra)."""

from __future__ import annotations

import argparse
from pathlib import Path

from glove_io.argtypes import int_range, non_negative_int, positive_int
from glove_io.labels import ACTIONS

SETUPS = ("shipped", "paper")


def add_train_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", required=True, type=Path,
                        help="the ONNX model to write (with .log.csv and .train.json beside it; existing "
                             "files need --overwrite)")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing model and its logs")
    parser.add_argument("--setup", choices=SETUPS, default="shipped",
                        help="shipped (default) or the paper's setup (docs/evaluation/README.md)")
    parser.add_argument("--seed", type=non_negative_int, default=0)
    parser.add_argument("--iterations", type=non_negative_int,
                        help="critic steps (default: the setup's; 0 = the priors alone, as shipped)")
    parser.add_argument("--batch-size", type=positive_int)
    parser.add_argument("--g-channels", type=int_range(1, 1024), help="generator width (paper 64)")
    parser.add_argument("--res-blocks", type=int_range(0, 64), help="generator residual blocks (paper 6)")
    parser.add_argument("--layout", choices=("angles+velocity", "angles"), help="codec layout")
    parser.add_argument("--k", type=int_range(2, 128), default=9,
                        help="keyframes per gesture, 2..128 (paper 9)")
    parser.add_argument("--pairs", action=argparse.BooleanOptionalAction, default=None,
                        help="add an L1 loss toward ground-truth emotional versions where the data has them")
    parser.add_argument("--performers", type=positive_int, default=4,
                        help="synthetic performers (none: --no-synthetic)")
    parser.add_argument("--seeds", type=positive_int, default=4,
                        help="synthetic performances per (action, performer) (none: --no-synthetic)")
    parser.add_argument("--actions", default=",".join(ACTIONS), help="comma-separated synthetic actions")
    parser.add_argument("--no-synthetic", action="store_true", help="train on --corpus/--labels only")
    parser.add_argument("--corpus", type=Path, help="a corpus directory written by `emoglove corpus`")
    parser.add_argument("--labels", type=Path, action="append", default=[],
                        help="label CSV (file,emotion[,action,start_s,end_s,pair]) of your recordings")
    parser.add_argument("--threads", type=int_range(1, 256), default=2, help="torch threads per process")
    parser.add_argument("--nproc", type=int_range(1, 64), default=1,
                        help="processes (torchrun, DDP with gloo)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")

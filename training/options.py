"""Command-line options of training (torch-free, so `emoglove --help` stays fast without the train extra)."""

from __future__ import annotations

import argparse
from pathlib import Path

from glove_io.labels import ACTIONS

SETUPS = ("shipped", "paper")


def add_train_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", required=True, type=Path, help="the ONNX model to write")
    parser.add_argument("--setup", choices=SETUPS, default="shipped",
                        help="shipped (default) or the paper's setup (docs/evaluation/README.md)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--iterations", type=int, help="critic steps (default: the setup's)")
    parser.add_argument("--batch-size", type=int)
    parser.add_argument("--g-channels", type=int, help="generator width (paper 64)")
    parser.add_argument("--res-blocks", type=int, help="generator residual blocks (paper 6)")
    parser.add_argument("--layout", choices=("angles+velocity", "angles"), help="codec layout")
    parser.add_argument("--k", type=int, default=9, help="keyframes per gesture (paper 9)")
    parser.add_argument("--pairs", action=argparse.BooleanOptionalAction, default=None,
                        help="add an L1 loss toward ground-truth emotional versions where the data has them")
    parser.add_argument("--performers", type=int, default=4, help="synthetic performers")
    parser.add_argument("--seeds", type=int, default=4, help="synthetic performances per (action, performer)")
    parser.add_argument("--actions", default=",".join(ACTIONS), help="comma-separated synthetic actions")
    parser.add_argument("--no-synthetic", action="store_true", help="train on --corpus/--labels only")
    parser.add_argument("--corpus", type=Path, help="a corpus directory written by `emoglove corpus`")
    parser.add_argument("--labels", type=Path, action="append", default=[],
                        help="label CSV (file,emotion[,action,start_s,end_s,pair]) of your recordings")
    parser.add_argument("--threads", type=int, default=2, help="torch threads per process")
    parser.add_argument("--nproc", type=int, default=1, help="processes (torchrun, DDP with gloo)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")

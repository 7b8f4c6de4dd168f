"""Reconstruction error against the keyframe count k, per action, and the k chosen (paper §3.2).

Measures the synthetic corpus (generated in memory: every action x emotion for --performers performers
and --takes takes each), or a corpus folder built by `emoglove corpus build` (--corpus DIR). Prints a
Markdown table: RMS spline reconstruction error in degrees for each k and action, then the k chosen
(smallest k with mean error <= --tolerance).
"""

from __future__ import annotations

import argparse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--kmin", type=int, default=3, help="smallest k (default 3)")
    parser.add_argument("--kmax", type=int, default=20, help="largest k (default 20)")
    parser.add_argument("--corpus", metavar="DIR", help="a corpus folder (default: generate in memory)")
    parser.add_argument("--performers", type=int, default=2, help="performers to generate (default 2)")
    parser.add_argument("--takes", type=int, default=1,
                        help="takes per performer, action and emotion (default 1)")
    parser.add_argument("--tolerance", type=float, default=1.0,
                        help="k chosen = smallest k with mean RMS error <= this, degrees (default 1)")
    parser.add_argument("--method", choices=("optimal", "greedy"), default="optimal",
                        help="keyframe selection (default optimal)")
    parser.add_argument("--spline", default="pchip",
                        help="spline kind for the reconstruction (default pchip)")


def run(args: argparse.Namespace) -> int:
    from glove_io.errors import BadInput
    from glove_io.progress import progress_bar
    from realtime.kselect import error_table
    from realtime.reconstruct import SPLINE_KINDS

    if not 2 <= args.kmin <= args.kmax:
        raise BadInput(f"--kmin {args.kmin} / --kmax {args.kmax}: need 2 <= kmin <= kmax")
    if args.spline not in SPLINE_KINDS:
        raise BadInput(f"--spline {args.spline!r}: expected one of {', '.join(SPLINE_KINDS)}")
    if args.performers < 1 or args.takes < 1:
        raise BadInput("--performers and --takes must be at least 1")
    motions = _corpus_motions(args)
    items = ((m.meta["action"], m.times, m.angles) for m in motions)
    table = error_table(progress_bar(items, total=len(motions), desc="gestures", unit="gesture"),
                        range(args.kmin, args.kmax + 1), args.tolerance, args.method, args.spline)
    print(table.to_markdown())
    overall = table.chosen.get("all", next(iter(table.chosen.values())))
    print(f"\nk chosen for the hand (all actions): {overall}")
    return 0


def _corpus_motions(args: argparse.Namespace) -> list:
    from glove_io.labels import ACTIONS, EMOTIONS

    if args.corpus:
        from glove_io.synth import load_corpus

        corpus = load_corpus(args.corpus)
        order = {a: i for i, a in enumerate(ACTIONS)}
        return sorted(corpus, key=lambda m: order.get(m.meta["action"], len(order)))
    from glove_io.synth import generate_gesture

    return [generate_gesture(a, e, performer=p, seed=s) for a in ACTIONS for e in EMOTIONS
            for p in range(args.performers) for s in range(args.takes)]

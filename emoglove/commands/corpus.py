"""Build or plot the synthetic emotional hand-motion corpus. `build --out DIR --seed N [--performers P]
[--takes T]` performs every (performer, action, take) in all five emotions (ground-truth pairs) and
writes DIR/clips.npz, labels.csv and a versioned, content-hashed manifest.json (the same seed gives
the same manifest hash). `plot --out DIR [--action A]` writes one figure per emotion of one action's
finger curves, and one with all five side by side.
"""

from __future__ import annotations

import argparse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="corpus_command", metavar="{build,plot}", required=True)
    build = sub.add_parser("build", help="generate the corpus into a folder")
    build.add_argument("--out", required=True, help="output folder")
    build.add_argument("--seed", type=int, default=0, help="corpus seed (default 0)")
    build.add_argument("--performers", type=int, default=None, help="number of performers (default 8)")
    build.add_argument("--takes", type=int, default=3,
                       help="performances per performer and action (default 3)")
    build.add_argument("--rate", type=float, default=120.0, help="frames per second (default 120)")
    plot = sub.add_parser("plot", help="figures of one action's finger curves per emotion")
    plot.add_argument("--out", required=True, help="output folder for the PNG files")
    plot.add_argument("--action", default="crawling", help="which action (default crawling)")
    plot.add_argument("--performer", type=int, default=0)
    plot.add_argument("--seed", type=int, default=0)


def run(args: argparse.Namespace) -> int:
    if args.corpus_command == "plot":
        from glove_io.synth.plot import plot_emotion_curves

        for path in plot_emotion_curves(args.out, args.action, args.performer, args.seed):
            print(path)
        return 0

    import json
    import time

    from tqdm import tqdm

    from glove_io.synth.corpus import build_corpus, manifest_hash
    from glove_io.synth.performers import DEFAULT_PERFORMERS

    start = time.perf_counter()
    bars: list[tqdm] = []  # made on the first progress call, so that bad input prints one clean line

    def progress(done: int, total: int) -> None:
        if not bars:
            bars.append(tqdm(total=total, unit="performance", desc="corpus", leave=False))
        bars[0].update(done - bars[0].n)

    try:
        manifest = build_corpus(args.out, seed=args.seed, takes=args.takes, rate=args.rate,
                                performers=args.performers or DEFAULT_PERFORMERS, on_progress=progress)
    finally:
        for bar in bars:
            bar.close()
    info = json.loads(manifest.read_text())
    print(f"wrote {manifest}: {info['clips']} clips ({info['pairs']} performances x "
          f"{len(info['emotions'])} emotions), {info['frames']} frames, "
          f"in {time.perf_counter() - start:.1f} s")
    print(f"content hash {info['content_hash']}")
    print(f"manifest hash {manifest_hash(manifest)}")
    return 0

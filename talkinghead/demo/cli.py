"""``talkinghead demo``: the subcommand of :mod:`talkinghead.demo`."""

from __future__ import annotations

import time
from pathlib import Path

from talkinghead._cliutil import examples, int_range
from talkinghead.system.cli import print_sync, print_table
from talkinghead.system.settings import TrainSettings

#: The options ``talkinghead demo`` shares with ``talkinghead train`` (fields of TrainSettings).
SHARED = ("n_hidden", "recipe", "blstm_nodes", "epochs", "patience", "min_delta", "shape_weight")


def register(subparsers) -> None:
    d = subparsers.add_parser("demo", help="the whole system on the built-in synthetic speaker, in minutes",
                              description="Synthesise a small corpus of the built-in speaker (Festival audio when "
                              "installed), build the AAM, extract L/V, train FBB with early stopping, evaluate "
                              "against frame-wise baselines, and render demo.mp4 (held-out utterance, side by side) "
                              "and tts.mp4 (text-driven, when Festival is installed). Reuses earlier results.",
                              epilog=examples("talkinghead demo -o demo/", "talkinghead demo -o quick/ --quick"))
    d.add_argument("-o", "--output", type=Path, default=Path("talkinghead-demo"),
                   help="output directory (default ./talkinghead-demo)")
    d.add_argument("--utterances", type=int_range(1, 593), default=None, help="ARCTIC prompts to synthesise (default 60)")
    d.add_argument("--seed", type=int_range(0), default=0,
                   help="seed of the corpus, the split, the AAM sample and the training (default 0)")
    TrainSettings.add_arguments(d, only=SHARED, defaults={
        "epochs": "40; --quick: 3", "n_hidden": "128; --quick: 16", "patience": "8; --quick: 3", "recipe": "fast",
        "min_delta": "0", "blstm_nodes": "per-direction", "shape_weight": "cootes"})
    d.add_argument("--quick", action="store_true", help="smoke-test sizes (12 utterances, FBB-16, 3 epochs)")
    d.add_argument("--no-festival", action="store_true", help="no audio and no tts.mp4 even if Festival exists")
    d.add_argument("--text", default=None, help="sentence for tts.mp4")
    d.add_argument("--jobs", type=int_range(1), default=None, help="worker processes for the corpus (default: CPUs)")
    d.add_argument("--preset", choices=["paper"], default=None,
                   help="corpus preset (talkinghead corpus synth --preset; with --utterances N the first N prompts)")
    d.add_argument("--no-progress", action="store_true", help="no progress bars")
    d.set_defaults(func=_demo)


def _demo(args) -> int:
    from talkinghead.demo.run import DemoSettings, demo

    kw = {name: getattr(args, name) for name in ("utterances", "text", "jobs", "preset")
          if getattr(args, name) is not None}
    if args.no_festival:
        kw["festival"] = False
    base = DemoSettings.quick() if args.quick else DemoSettings()
    settings = base.replace(**kw, train=TrainSettings.from_args(args, base.train))
    t0 = time.perf_counter()
    s = demo(args.output, settings, progress=not args.no_progress)
    c = s["corpus"]
    print(f"corpus: {c['utterances']} utterances, {c['frames']} frames (train {c['split']['train']}, "
          f"valid {c['split']['valid']}, test {c['split']['test']}); audio: "
          f"{'festival' if s['festival'] else 'none'}")
    a, tr = s["aam"], s["training"]
    print(f"AAM: {a['n_shape']} shape, {a['n_texture']} texture, {a['n_appearance']} appearance components; "
          f"{tr['name']} ({tr['n_params']} parameters, recipe {tr['recipe']['name']}): best epoch "
          f"{tr['best_epoch']} of {tr['n_epochs']}")
    if s.get("hmm"):
        h = s["hmm"]
        unit = "tied states" if "tree" in h["name"] else "phone HMMs"
        print(f"{h['name']}: {h['n_models']} {unit} in {h['seconds']['total']:.1f} s")
    print("test split metrics (RMSE: lower is better; correlation: higher is better):")
    print_table(s["metrics"])
    print_sync(s["metrics"])
    out = Path(args.output)
    print(f"wrote {out / 'demo.mp4'} (utterance {s['demo_video']['utterance']}: "
          f"{' | '.join(s['demo_video']['panels'])})")
    if s["tts_video"]:
        print(f"wrote {out / 'tts.mp4'} ({s['tts_video']['text']!r})")
    print(f"wrote {out / s['report']} (metrics, curves, trajectories, key frames; open it in a browser)")
    print(f"total {time.perf_counter() - t0:.1f} s; details in {out / 'demo.json'}")
    return 0

"""``talkinghead baseline train``: the HMM baseline of Section 5.3 (:mod:`talkinghead.hmm`).

Example::

    talkinghead train corpus/ -o fbb128/                       # the network
    talkinghead baseline train corpus/ -o hmm/ --like fbb128/  # the HMM on the same AAM and labels
    talkinghead evaluate hmm/                                  # any command that takes a run
"""

from __future__ import annotations

from pathlib import Path

from talkinghead._cliutil import count_or_fraction, examples, float_range, int_range


def register(subparsers) -> None:
    b = subparsers.add_parser("baseline", help="train, info: the HMM baseline of Section 5.3 (ML + MGE, trajectories by MLPG)",
                              description="Five-state left-to-right phone HMMs over [V | ΔV | ΔΔV], trained "
                              "within the phone boundaries, refined by minimum generation error; synthesis by "
                              "MLPG. The run directory takes the place of a network run in evaluate, "
                              "synthesize and compare.",
                              epilog=examples("talkinghead baseline train corpus/ -o hmm/ --like fbb128/"))
    sub = b.add_subparsers(dest="baseline", metavar="ACTION", required=True)
    t = sub.add_parser("train", help="train the HMM baseline on a corpus",
                       description="Writes aam.npz, hmm.npz, run.json and train/history.json into the run "
                       "directory (the shape of a network run).",
                       epilog=examples("talkinghead baseline train corpus/ -o hmm/ --like fbb128/",
                                       "talkinghead baseline train corpus/ -o hmm-tree-mge/ --like fbb128/ --context tree "
                                       "--ml-from hmm-tree/"))
    t.add_argument("corpus", type=Path, help="corpus directory")
    t.add_argument("-o", "--output", required=True, type=Path, help="run directory")
    t.add_argument("--like", type=Path, help="a network run whose AAM and label settings to reuse (same V)")
    t.add_argument("--context", choices=("mono", "tri", "tree"), default="mono",
                   help="monophones (default), triphones backing off to monophones below --min-count, or "
                   "triphone states clustered by decision trees (MDL; the HTS system of the paper's reference)")
    t.add_argument("--training", choices=("baum-welch", "viterbi"), default="baum-welch",
                   help="baum-welch (default: Viterbi initialisation, then Baum-Welch within the segments "
                   "(HRest) and over whole utterances with free phone boundaries (HERest), as the reference's "
                   "ML training) or viterbi (segmental k-means within the label boundaries only; faster)")
    t.add_argument("--bw-iter", type=int_range(0), default=5, help="HRest passes (default 5)")
    t.add_argument("--embedded-iter", type=int_range(0), default=5, help="HERest passes (default 5)")
    t.add_argument("--mdl-factor", type=float_range(0), default=1.0,
                   help="scale of the MDL penalty of the trees (default 1.0; larger: fewer leaves)")
    t.add_argument("--min-occupancy", type=float_range(0), default=10.0,
                   help="least occupancy of a tree leaf, HMM frames (default 10)")
    t.add_argument("--boundary-slack", type=int_range(0), default=4,
                   help="HERest pruning band: a phone may move this many video frames past its labelled "
                   "boundaries (default 4)")
    t.add_argument("--min-count", type=int_range(1), default=10, help="segments a triphone needs (default 10)")
    t.add_argument("--mge-epochs", type=int_range(0), default=10, help="MGE epochs (default 10; 0: ML only)")
    t.add_argument("--mge-lr", type=float_range(0), default=1.0, help="MGE first step, as a fraction of the exact line-search step (default 1.0; "
                   "it decays over the epochs)")
    t.add_argument("--ml-from", type=Path, metavar="RUN",
                   help="start MGE from the models of this ML-only baseline run (--mge-epochs 0, same corpus, "
                   "AAM, labels, --context and --training) instead of training them again")
    t.add_argument("--mge-variances", action="store_true",
                   help="MGE refines the state variances too (log-variance steps; default: the means only)")
    t.add_argument("--max-iter", type=int_range(1), default=20, help="Viterbi re-estimation passes (default 20)")
    t.add_argument("--upsample", type=int_range(1), default=5,
                   help="HMM frames per video frame (default 5: every phone spans >= 5 HMM frames)")
    t.add_argument("--var-floor", type=float_range(0, 1), default=0.01, help="variance floor, fraction of the global (0.01)")
    t.add_argument("--aam", type=Path, help="use this AAM file (without --like) instead of building one")
    t.add_argument("--aam-sample", type=int_range(1), default=20000, help="random training frames for the AAM")
    t.add_argument("--n-shape", type=count_or_fraction, default=66, help="shape components (66)")
    t.add_argument("--n-texture", type=count_or_fraction, default=100, help="texture components (100)")
    t.add_argument("--n-appearance", type=count_or_fraction, default=87, help="appearance components (87)")
    t.add_argument("--seed", type=int_range(0), default=0, help="seed of the AAM sample (default 0)")
    t.add_argument("--overwrite", action="store_true", help="replace a run with other settings in the directory")
    t.add_argument("--no-progress", action="store_true", help="no progress bars (for logs and scripts)")
    t.set_defaults(func=_train)
    i = sub.add_parser("info", help="what a baseline run holds: models or tied states, tree leaves and questions",
                       description="Context, training, the number of models (or tied states) and, for tree "
                       "clustering, the leaves of each state position's tree and of the duration tree with "
                       "their first questions.",
                       epilog=examples("talkinghead baseline info hmm/"))
    i.add_argument("run", type=Path, help="a baseline run directory (or its hmm.npz)")
    i.add_argument("--json", action="store_true", help="print JSON")
    i.set_defaults(func=_info)


def _info(args) -> int:
    import json

    from talkinghead.hmm.model import load_hmms

    path = args.run / "hmm.npz" if args.run.is_dir() else args.run
    if not path.exists():
        from talkinghead.errors import ModelFileError

        raise ModelFileError("no hmm.npz here: not a baseline run", args.run)
    h = load_hmms(path)
    d = h.describe()
    d["name"] = ((h.meta or {}).get("pipeline") or {}).get("name")
    if args.json:
        print(json.dumps(d, indent=2))
        return 0
    print(f"{d['name'] or path}: context {d['context']}, training {d['training']}, {d['n_models']} "
          f"{'tied states' if d['context'] == 'tree' else 'models'} of {d['states_per_phone']} states")
    for t in d.get("trees", []):
        print(f"  {t['tree']:<9} {t['leaves']:>5} leaves; first questions: {', '.join(t['first_questions']) or '-'}")
    return 0


def _train(args) -> int:
    from talkinghead.hmm.run import train_baseline

    r = train_baseline(args.corpus, args.output, like=args.like, context=args.context, mge_epochs=args.mge_epochs,
                       aam=args.aam, aam_sample=args.aam_sample, upsample=args.upsample, var_floor=args.var_floor,
                       aam_params={"n_shape": args.n_shape, "n_texture": args.n_texture,
                                   "n_appearance": args.n_appearance},
                       min_count=args.min_count, max_iter=args.max_iter, mge_lr=args.mge_lr, seed=args.seed,
                       overwrite=args.overwrite, progress=not args.no_progress, training=args.training,
                       bw_iter=args.bw_iter, embedded_iter=args.embedded_iter, mdl_factor=args.mdl_factor,
                       min_occupancy=args.min_occupancy, boundary_slack=args.boundary_slack,
                       mge_variances=args.mge_variances, ml_from=args.ml_from)
    s = r.seconds
    print(f"trained {r.name}: {r.n_models} models on {r.n_train} utterances ({r.n_valid} validation), "
          f"{r.ml_iterations} ML passes; {s['ml']:.1f} s ML + {s['mge']:.1f} s MGE ({s['total']:.1f} s in all)")
    if r.mge_before:
        fmt = lambda v: "-" if v is None else f"{v:.4g}"  # noqa: E731
        print(f"MGE generation RMSE: train {fmt(r.mge_before['train_rmse'])} -> {fmt(r.mge_after['train_rmse'])}, "
              f"validation {fmt(r.mge_before['valid_rmse'])} -> {fmt(r.mge_after['valid_rmse'])}")
    print(f"wrote {r.hmm_path}, {r.aam_path}, {r.history_path}")
    return 0

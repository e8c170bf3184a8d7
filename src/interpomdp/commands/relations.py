"""``interpomdp relations``: evaluate relation models on real houses, train the learned one, serve
a local language model for the llm backend."""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

from interpomdp.errors import ConfigError, did_you_mean, shown
from interpomdp.files import check_writable
from interpomdp.knowledge import RELATION_MODELS, ROOM_TYPES, evaluate_receptacles, make_relation_model
from interpomdp.knowledge.scene_graph import FEATURES
from interpomdp.world.house import House
from interpomdp.world.procthor import load_house

HOUSES_ENV = "INTERPOMDP_HOUSES"
EVAL_GENERATED_SEEDS = range(10_000, 10_010)  # the benchmark's generated houses, unseen in training


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("relations", help="relation models: evaluate, train, query",
                                   description=__doc__)
    sub = parser.add_subparsers(dest="relations_command", metavar="ACTION", required=True)

    ev = sub.add_parser("eval", help="rank each object's true receptacle among the furniture")
    _backend_options(ev)
    ev.add_argument("--houses", nargs="+", type=Path, metavar="PATH",
                    help="house JSON files or folders (default: $INTERPOMDP_HOUSES, else "
                         "shared/procthor/houses next to the checkout, else 10 generated houses)")
    ev.add_argument("--furniture-only", action="store_true",
                    help="rank by C_of (how likely the object is on a furniture type) alone, "
                         "without C_room (how likely it is in a room type)")
    ev.add_argument("--json", action="store_true",
                    help="print JSON (keys top1, top3, mrr: the mean reciprocal rank of the true "
                         "receptacle, n, ...)")
    ev.set_defaults(func=run_eval)

    tr = sub.add_parser("train", help="train the learned GATv2 relation model (needs torch, pyg)")
    tr.add_argument("--out", type=Path, required=True, metavar="FILE", help="checkpoint to write")
    tr.add_argument("--houses", nargs="+", type=Path, metavar="PATH",
                    help="training house JSON files or folders (default: generated houses)")
    tr.add_argument("--generated", type=int, default=90, metavar="N",
                    help="number of generated training houses when --houses is not given")
    tr.add_argument("--relations", type=int, default=1500, help="object-furniture relations")
    tr.add_argument("--epochs", type=int, default=300)
    tr.add_argument("--batch-size", type=int, default=16)
    tr.add_argument("--lr", type=float, default=1e-4)
    tr.add_argument("--seed", type=int, default=0)
    tr.add_argument("--features", default="sentence", metavar="|".join(FEATURES),
                    help="node / relation features: sentence-encoder embeddings of the names and "
                         "relation phrases (the paper's; needs the embeddings extra), or hashed "
                         "words (default: %(default)s)")
    tr.add_argument("--json", action="store_true", help="print the training summary as JSON")
    tr.set_defaults(func=run_train)

    cv = sub.add_parser("convert", help="rewrite a former torch (.pt) learned-model checkpoint as a "
                                        "numpy one, which loads without torch (reading it needs torch)")
    cv.add_argument("checkpoint", type=Path, metavar="FILE", help="the former checkpoint (.pt)")
    cv.add_argument("--out", type=Path, required=True, metavar="FILE.npz", help="checkpoint to write")
    cv.set_defaults(func=run_convert)

    q = sub.add_parser("query", help="print where target types are likely: on which furniture "
                                     "(C_of) and in which room (C_room), most likely first")
    _backend_options(q)
    q.add_argument("targets", nargs="+", metavar="TYPE")
    q.add_argument("--furniture", nargs="+", metavar="TYPE",
                   help="furniture types (default: every type the house set uses)")
    q.add_argument("--top", type=int, default=5,
                   help="how many furniture types and rooms to print per target (default 5)")
    q.set_defaults(func=run_query)

    sv = sub.add_parser("serve", help="serve a local language model for --backend llm "
                                      "(needs the local-llm extra)")
    sv.add_argument("--port", type=int, default=8000, help="loopback port (default: %(default)s)")
    sv.add_argument("--model", type=Path, metavar="FILE.gguf",
                    help="a GGUF model to serve (default: the packaged Gemma 3 270M)")
    sv.add_argument("--context", type=int, default=2048, metavar="TOKENS",
                    help="context window in tokens (default: %(default)s)")
    sv.add_argument("--threads", type=int, metavar="N", help="CPU threads (default: llama.cpp's)")
    sv.set_defaults(func=run_serve)


def _backend_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--backend", default="commonsense", metavar="NAME",
                        help=f"relation backend: {', '.join(RELATION_MODELS)}")
    parser.add_argument("--model", type=Path, metavar="FILE",
                        help="checkpoint of the learned backend (from 'interpomdp relations train'; "
                             "default: $INTERPOMDP_RELATION_MODEL, else the one shipped with interpomdp)")


def _model(args: argparse.Namespace):
    if args.backend == "learned":
        from interpomdp.knowledge.learned import default_checkpoint

        path = args.model if args.model is not None else default_checkpoint()
        if path is None:
            raise ConfigError("--backend learned needs --model FILE: no checkpoint is shipped or set "
                              "(train one with `interpomdp relations train --out FILE`)")
        return make_relation_model("learned", path=path)
    if args.model is not None:
        raise ConfigError(f"--model is only for --backend learned, not {args.backend!r}")
    return make_relation_model(args.backend)


def default_house_paths() -> list[Path]:
    """``$INTERPOMDP_HOUSES`` (a folder or file), else ``shared/procthor/houses`` beside or above
    the working directory (the layout of this project's checkout)."""
    if os.environ.get(HOUSES_ENV):
        return [Path(os.environ[HOUSES_ENV])]
    here = Path.cwd().resolve()
    for base in (here, *here.parents):
        for candidate in (base / "shared" / "procthor" / "houses",
                          base.parent / "shared" / "procthor" / "houses"):
            if candidate.is_dir():
                return [candidate]
    raise ConfigError("no houses given and none found: pass --houses PATH... or set "
                      f"${HOUSES_ENV} to a folder of ProcTHOR house JSON files")


def evaluation_houses(paths: list[Path] | None) -> tuple[list[House], str]:
    """The houses to evaluate on and where they come from: ``paths``, else the default real houses,
    else generated houses with the benchmark's seeds (never the learned model's training seeds)."""
    if paths:
        return load_houses(paths), ", ".join(map(str, paths))
    try:
        default = default_house_paths()
    except ConfigError:
        from interpomdp.world.generator import generated_house

        seeds = EVAL_GENERATED_SEEDS
        return ([generated_house(s) for s in seeds],
                f"generated houses {seeds.start}-{seeds.stop - 1} (no real houses found)")
    return load_houses(default), ", ".join(map(str, default))


def load_houses(paths: list[Path]) -> list[House]:
    """Every house JSON named by ``paths`` (files, or folders of ``*.json``), in sorted order."""
    files: list[Path] = []
    for path in paths:
        if path.is_dir():
            found = sorted(path.glob("*.json"))
            if not found:
                raise ConfigError(f"{path}: folder holds no *.json house files")
            files.extend(found)
        elif path.is_file():
            files.append(path)
        else:
            raise ConfigError(f"{path}: no such house file or folder")
    return [load_house(f) for f in files]


def run_eval(args: argparse.Namespace) -> int:
    model = _model(args)
    houses, source = evaluation_houses(args.houses)
    start = time.perf_counter()
    score = evaluate_receptacles(model, houses, use_rooms=not args.furniture_only)
    seconds = time.perf_counter() - start
    stats = getattr(model, "stats", None)
    if args.json:
        out = {"backend": args.backend, **score.as_dict(), "source": source,
               "seconds": round(seconds, 4)}
        if stats is not None:
            out["llm"] = {**vars(stats), "mode": model.config.mode}
            out["answers"] = stats.answer_counts()
        print(json.dumps(out, indent=1))
        return 0
    print(f"backend  {args.backend}{' (furniture type only)' if args.furniture_only else ''}")
    print(f"houses   {score.houses} ({source}): {score.n} objects on furniture, "
          f"{score.skipped} elsewhere")
    print(f"{'':8} {'model':>7} {'uniform':>8}")
    for label, value, base in (("top-1", score.top1, score.uniform_top1),
                               ("top-3", score.top3, score.uniform_top3),
                               ("MRR", score.mrr, score.uniform_mrr)):
        print(f"{label:8} {value:7.3f} {base:8.3f}")
    print(f"time     {seconds:.3f} s")
    if stats is not None:
        counts = stats.answer_counts()
        share = counts["share_from_model"]
        print(f"llm      {model.config.mode} mode: {stats.requests} requests, {stats.cache_hits} "
              f"cache hits, {stats.fallbacks} fallbacks to commonsense")
        print(f"answers  {counts['from_model']} from the model, {counts['from_fallback']} from the "
              f"fallback ({'-' if share is None else f'{100 * share:.1f} %'} from the model)")
    return 0


def run_convert(args: argparse.Namespace) -> int:
    from interpomdp.knowledge.learned import LearnedRelationModel

    check_writable(args.out, "--out", folder=False)
    model = LearnedRelationModel.load(args.checkpoint)
    model.save(args.out)
    print(f"wrote {args.out} ({len(model.vocabulary)} types, {model.net.hyperparameters()})")
    return 0


def run_train(args: argparse.Namespace) -> int:
    from interpomdp.knowledge.learned import (
        TrainConfig,
        generated_houses,
        torch_backend,
        train_relation_model,
    )

    check_writable(args.out, "--out", folder=False)  # before training, not after it
    torch_backend()  # torch is there, before the houses are built
    if args.houses:
        houses = load_houses(args.houses)
    else:
        houses = generated_houses(args.generated, seed=args.seed)
    config = TrainConfig(relations=args.relations, epochs=args.epochs, batch_size=args.batch_size,
                         lr=args.lr, seed=args.seed, features=args.features)
    model, summary = train_relation_model(houses, config)
    model.save(args.out)
    if args.json:
        print(json.dumps({**summary, "out": str(args.out)}, indent=1))
    else:
        print(f"trained on {summary['relations']} relations from {summary['houses']} houses, "
              f"{summary['epochs']} epochs in {summary['seconds']:.1f} s "
              f"(final loss {summary['final_loss']:.4f}); wrote {args.out}")
    return 0


def run_serve(args: argparse.Namespace) -> int:
    from interpomdp.knowledge import local_server
    from interpomdp.knowledge.llm import MODES

    if not 1 <= args.port <= 65535:
        raise ConfigError(f"--port must be 1..65535, got {args.port}")
    if args.context < 256 or (args.threads is not None and args.threads < 1):
        raise ConfigError(f"--context must be >= 256 and --threads >= 1 (got {args.context}, "
                          f"{args.threads})")
    if not local_server.server_available():
        raise ConfigError(f"`relations serve` needs llama-cpp-python's server and the packaged "
                          f"model: {local_server.INSTALL}")
    if args.model is None:
        print(local_server.SMALL_MODEL_NOTE, flush=True)
        model, alias, chat_format = local_server.packaged_model(), local_server.PACKAGED_ALIAS, "gemma"
    else:
        model, alias, chat_format = args.model, args.model.stem, None
    print(f"loading {model} ...", flush=True)
    app = local_server.make_app(model, alias, args.context, args.threads, chat_format)

    def ready() -> None:
        print(f"serving {alias} on http://{local_server.HOST}:{args.port}/v1 (Ctrl-C stops); point "
              "the llm backend at it with:")
        for mode in MODES:
            env = local_server.settings(args.port, alias, mode)
            print(f"  {mode + ':':10} " + " ".join(f"{k}={v}" for k, v in env.items()))
        print(flush=True)

    try:
        local_server.serve(app, args.port, ready)
    except KeyboardInterrupt:
        pass
    print("server stopped", flush=True)
    return 0


def run_query(args: argparse.Namespace) -> int:
    if args.top < 1:
        raise ConfigError(f"--top must be at least 1, got {args.top}")
    model = _model(args)
    known = getattr(model, "types", None)  # the table backends know a fixed set of types
    for target in args.targets:
        if known is not None and target not in known:
            raise ConfigError(f"unknown target type {shown(target)} for the {args.backend} relation "
                              f"model{did_you_mean(target, known)} (it knows {len(known)} ProcTHOR "
                              "object types)")
    furniture = args.furniture
    if furniture is None:
        houses, _ = evaluation_houses(None)
        furniture = sorted({f.type for h in houses for f in h.furniture})
    rel = model.relations(args.targets, furniture, rooms=ROOM_TYPES)
    for i, target in enumerate(rel.targets):
        places = sorted(zip(rel.c_of[i], rel.furniture, strict=True), reverse=True)[:args.top]
        rooms = sorted(zip(rel.c_room[i], rel.rooms, strict=True), reverse=True)[:args.top]
        print(f"{target}  ({rel.attributes[i].category}: {rel.attributes[i].usage})")
        print("  on:   " + ", ".join(f"{name} {p:.2f}" for p, name in places))
        print("  room: " + ", ".join(f"{name} {p:.2f}" for p, name in rooms))
    return 0

"""Which skin has which model, and from what data; and whether a model folder is sound.

    seaskin-host models list  [--folder models]
    seaskin-host models check [--folder models] [--skin FILE] [--log taxels.blf] [--generic DIR]
    seaskin-host models patterns --model DIR --dive DIR [--node N] [--config gateway.toml]

``list`` prints one row per model of the folder (the gateway's ``[model] folder``): the
serials its card names (or ``generic``), and its provenance from the card: the dataset's
taxel log, the number of loads, when it was exported, its held-out R² per axis and its
sha256. ``check`` checks every card as the gateway would (model file present, sha256,
readable card), its taxel layout against the skin file, that no serial is named by two
cards; with ``--log``, it lists the serials the skins sent on that CAN log (SKIN_ID
frames) and the model each would get, and a serial with no model is a problem (unless
``--generic`` names the fallback). Every problem is one line; any problem: exit 2.
``patterns`` replays a clean run of the model's skin (a ``seaskin-sim dive`` folder or a
CAN log) through the gateway's pipeline, fits the directions its baselines move along
(``evaluation/drift.py``) and writes them into the card as
``input_stats.baseline_patterns`` (atomically; the model file and its sha256 unchanged):
the gateway then flags ``taxel_drift`` on that skin.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

NAME = "models"
HELP = ("list a model folder's models by skin serial; check cards, skins and a log's serials;"
        " fit a skin's baseline patterns into its card")
AXES = ("fx", "fy", "fz", "tz")


def add_arguments(p: argparse.ArgumentParser) -> None:
    sub = p.add_subparsers(dest="action", metavar="ACTION", required=True)
    ls = sub.add_parser("list", help="each model: its skins' serials and its provenance")
    ck = sub.add_parser("check", help="check every card, the skin layout, duplicate serials "
                                      "and (--log) the serials seen on a log")
    for q in (ls, ck):
        q.add_argument("--folder", type=Path, default=Path("models"),
                       help="model folder: one sub-folder per model (default %(default)s)")
    ck.add_argument("--skin", type=Path,
                    help="skin geometry TOML (default: the seed's seven-taxel skin)")
    ck.add_argument("--log", type=Path, help="CAN log whose skin serials to look up")
    ck.add_argument("--generic", type=Path,
                    help="the generic model the gateway is configured with (its fallback)")
    pt = sub.add_parser("patterns", help="fit the skin's baseline patterns from a clean run "
                                         "into the model's card (the taxel_drift flag)")
    pt.add_argument("--model", type=Path, required=True, help="model folder whose card to "
                                                               "write")
    pt.add_argument("--dive", type=Path, required=True,
                    help="a clean run of the card's skin: a seaskin-sim dive folder "
                         "(taxels.blf) or a CAN log")
    pt.add_argument("--node", type=int, default=0, help="the skin's node (default 0)")
    pt.add_argument("--config", type=Path,
                    help="gateway config TOML (default: the packaged one)")
    pt.add_argument("--limit-mv", type=float, default=20.0,
                    help="a taxel's baseline this far off the patterns is drifting "
                         "(default %(default)s mV)")


def run(args: argparse.Namespace) -> int:
    from seaskin_gateway.model_library import ModelLibrary

    if args.action == "patterns":
        return _patterns(args)
    lib = ModelLibrary.scan(args.folder)
    if args.action == "list":
        return _list(lib)
    return _check(lib, args)


def _provenance(card: Any) -> dict[str, str]:
    t = card.training or {}
    split = t.get("split") or {}
    loads = sum(int(split.get(k) or 0) for k in ("train_trials", "val_trials", "test_trials"))
    if not loads:
        loads = int((t.get("conditions") or {}).get("loads") or 0)
    r2 = (card.metrics or {}).get("r2") or {}
    # every dataset's log (a model trained on a testbed and its contact-spread run: both)
    logs = [str(d.get("source", {}).get("taxels")) for d in t.get("datasets") or []
            if isinstance(d, dict) and isinstance(d.get("source"), dict)
            and d["source"].get("taxels")]
    one = (t.get("dataset") or {}).get("taxels")
    return {"dataset": " + ".join(logs) if logs else str(one or "-"),
            "loads": str(loads or "-"), "created": card.created[:10] or "-",
            "r2": " ".join(f"{float(r2[a]):.4f}" if a in r2 else "-" for a in AXES)}


def _fail(lib: Any, problems: list[str]) -> None:
    """Each problem on its own line (stderr), then the one-line error: exit 2."""
    import sys

    from seaskin_gateway.core.errors import SeaskinError

    for problem in problems:
        print(f"problem: {problem}", file=sys.stderr)
    if problems:
        raise SeaskinError(f"models: {len(problems)} problem{'s' if len(problems) > 1 else ''}"
                           f" in {lib.folder}")


def _list(lib: Any) -> int:
    rows = [("model", "skins", "loads", "created", "R² fx fy fz tz", "sha256", "dataset")]
    for m in lib.models:
        c = m.card
        skins = ", ".join(c.serials) or ("generic" if c.generic else "(none named)")
        if c.generic and c.serials:
            skins += " (generic)"
        p = _provenance(c)
        rows.append((m.folder.name, skins, p["loads"], p["created"], p["r2"], c.sha256[:12],
                     p["dataset"]))
    print(f"{lib.folder}: {len(lib.models)} models")
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]) - 1)]
    for r in rows:
        print("  ".join(v.ljust(w) for v, w in zip(r, widths, strict=False)) + "  " + r[-1])
    _fail(lib, list(lib.problems))
    return 0


def _check(lib: Any, args: argparse.Namespace) -> int:
    from seaskin_gateway.config_files import load_skin
    from seaskin_gateway.core.errors import ModelError
    from seaskin_gateway.modelfiles import load_card

    problems = list(lib.problems)
    skin = load_skin(args.skin)
    for m in lib.models:
        try:
            m.card.check_geometry(skin, str(m.folder / "card.json"))
        except ModelError as exc:
            problems.append(str(exc))
            continue
        named = ", ".join(m.card.serials) or ("generic" if m.card.generic else
                                              "no skin named: usable only as [model] path")
        print(f"ok  {m.folder.name}: sha256 {m.card.sha256[:12]} matches, taxels fit skin "
              f"{skin.name!r}; {named}")
    generic = None
    if args.generic is not None:
        generic = load_card(args.generic)[1]
        try:
            generic.check_geometry(skin, str(args.generic))
        except ModelError as exc:
            problems.append(str(exc))
    if args.log is not None:
        from seaskin_gateway.model_library import log_serials

        seen = log_serials(args.log)
        if not seen:
            problems.append(f"{args.log}: no SKIN_ID frames: a gateway with a model folder "
                            "gives these skins no model")
        for s in seen:
            entry = lib.for_serial(s.serial) if s.serial else None
            if entry is not None:
                print(f"log {args.log}: node {s.node} skin {s.serial} (t {s.timestamp:.3f} s) "
                      f"→ {entry.folder.name}")
            elif generic is not None:
                print(f"log {args.log}: node {s.node} skin {s.serial or '(none)'} → generic "
                      f"{generic.name} (no model of its own)")
            else:
                problems.append(f"{args.log}: node {s.node} skin {s.serial or '(no serial)'} "
                                f"has no model in {lib.folder}")
    _fail(lib, problems)
    print(f"{lib.folder}: {len(lib.models)} models, no problems")
    return 0


def _patterns(args: argparse.Namespace) -> int:
    from seaskin_gateway.config_files import load_gateway_config
    from seaskin_gateway.core.errors import DataError, ModelError
    from seaskin_gateway.modelfiles import load_card, save_card

    from ..evaluation.drift import card_with_patterns, replay_baselines

    if not (args.limit_mv > 0.0 and args.limit_mv < 1000.0):
        raise DataError(f"--limit-mv {args.limit_mv:g}: must be between 0 and 1000 mV")
    model_path, card = load_card(args.model)
    log = args.dive / "taxels.blf" if args.dive.is_dir() else args.dive
    if not log.exists():
        raise DataError(f"{log}: no such log (--dive: a seaskin-sim dive folder with "
                        "taxels.blf, or a CAN log)")
    cfg = load_gateway_config(args.config)
    finger = next((f for f in cfg.fingers if f.node == args.node), None)
    if finger is not None:
        card.check_geometry(finger.skin, str(model_path.parent / "card.json"))
    t, baseline_v, serial = replay_baselines(log, cfg, args.node)
    if t.shape[0] == 0:
        raise DataError(f"{log}: no samples from node {args.node}")
    if card.serials and serial not in card.serials:
        raise ModelError(f"{log}: node {args.node}'s skin is {serial or '(no serial)'}, not "
                         f"the card's ({', '.join(card.serials)}): fit a skin's patterns "
                         "from a run of that skin")
    fitted = card_with_patterns(card, t, baseline_v, cfg.baseline.tare_s,
                                f"{log} node {args.node} ({serial or 'no serial'})",
                                args.limit_mv / 1e3)
    target = save_card(fitted, model_path.parent)
    k = len(fitted.input_stats["baseline_patterns"]["patterns"][0])
    print(f"{target}: {k} baseline patterns of skin {serial or '(no serial)'} from "
          f"{t.shape[0]} samples of {log}, limit {args.limit_mv:g} mV")
    return 0

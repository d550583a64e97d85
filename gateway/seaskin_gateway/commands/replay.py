"""Replay a CAN log (any python-can format) through the gateway, as fast as possible.

OUT by suffix: ``.jsonl`` (one record per completed sample: t, node, finger, seq, raw_v,
taxel_v, baseline_v, wrench, wrench_filtered, depth_pa, flags, contact) or ``.mcap``.
At the end one JSON object of counters goes to stdout (``log_fd_frames`` and
``log_other_channel_frames``: frames left out, the ICD being classic CAN on one channel;
``log_truncated``: 1 if the log was cut short; ``no_model_samples``). Without
--config/--model/--models the demo's defaults are used (a model per skin from models/).
With a model folder each finger's model follows the serial its skin sends (SKIN_ID frames
in the log); samples before it, or of a skin the folder has no model for, come out
flagged no_model.
"""

from __future__ import annotations

import argparse
import json
import logging
import time
from pathlib import Path

from ._model_args import add_model_arguments

NAME = "replay"
HELP = "replay a CAN log offline into wrenches (.jsonl or .mcap)"
log = logging.getLogger(__name__)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("log", type=Path, help="CAN log (.blf .asc .log .csv .trc .db .mf4, "
                        "or .gz of one)")
    parser.add_argument("--channel", help="the log's channel to read, as python-can names it "
                        "(0, 1 in BLF/ASC; can0 in candump logs); default: the first one")
    parser.add_argument("--config", type=Path, help="gateway config (default: the demo's)")
    add_model_arguments(parser)
    parser.add_argument("--out", type=Path, required=True, help="OUT.jsonl or OUT.mcap")


def run(args: argparse.Namespace) -> int:
    from ..config_files import load_gateway_config
    from ..replay import replay_log

    cfg = load_gateway_config(args.config).with_models(args.models).with_model(args.model)
    t0 = time.monotonic()
    result = replay_log(args.log, args.out, cfg, progress=_progress, channel=args.channel)
    dt = time.monotonic() - t0
    log.info("%d samples in %.2f s (%.0f samples/s) → %s", result["samples"], dt,
             result["samples"] / dt if dt > 0 else 0.0, args.out)
    print(json.dumps(result), flush=True)
    return 0


def _progress(frames: int, samples: int) -> None:
    log.info("replay: %d frames, %d samples", frames, samples)

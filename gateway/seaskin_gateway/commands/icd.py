"""Show the CAN interface control document (the DBC every component loads).

``cantools dump "$(seaskin-gateway icd --path)"`` prints its frames.
"""

from __future__ import annotations

import argparse

from ..core.icd import default_dbc_path, load_icd

NAME = "icd"
HELP = "print the DBC's path or a summary of its frames"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--path", action="store_true", help="print only the DBC file's path")
    parser.add_argument("--dbc", help="another DBC to check and summarise")


def run(args: argparse.Namespace) -> int:
    if args.path:
        print(args.dbc or default_dbc_path())
        return 0
    icd = load_icd(args.dbc)
    print(f"{icd.source}: {len(icd.messages)} frames, {icd.bitrate // 1000} kbit/s, "
          f"{icd.volts_per_count:.6e} V/count")
    for fid in sorted(icd.messages):
        m = icd.messages[fid]
        print(f"  0x{fid:03X}  {m.name:<16} DLC {m.length}  {', '.join(m.fields)}")
    return 0

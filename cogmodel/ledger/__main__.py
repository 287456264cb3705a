"""``python -m cogmodel.ledger list | add RUN... | evaluate | distances``: the ledger of trained
agents (cogmodel/ledger/__init__.py; docs/inference.md, "The ledger").

- ``list``: one line per entry (``--csv`` for a table);
- ``add RUN... [--name NAME]``: keep finished runs in the ledger, then evaluate them;
- ``evaluate``: evaluate every entry that lacks the ledger's evaluation;
- ``distances [--out CSV]``: per specialist point, the squared distances between its seeds'
  play and from each to every amortized agent's play there.

Every command takes ``--root`` (default ``ledger``). A refusal is one line, before anything is written.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import torch

from cogmodel import ledger
from cogmodel.schema import ConfigError


def parser() -> argparse.ArgumentParser:
    """The command line: ``--root`` and one of the commands, each with its options."""
    parser = argparse.ArgumentParser(prog="python -m cogmodel.ledger", description=__doc__.split("\n\n")[0])
    parser.add_argument("--root", type=Path, default=ledger.ROOT, help="the ledger's directory (default: ledger)")
    commands = parser.add_subparsers(dest="command", required=True)
    listing = commands.add_parser("list", help="one line per entry")
    listing.add_argument("--csv", action="store_true", help="as CSV")
    adding = commands.add_parser("add", help="keep finished runs in the ledger, then evaluate them")
    adding.add_argument("runs", type=Path, nargs="+", help="finished training run directories")
    adding.add_argument("--name", help="the entry's name (one run only; default: kind, point, seed and budget)")
    evaluating = commands.add_parser("evaluate", help="evaluate every entry that lacks the ledger's evaluation")
    for command in (adding, evaluating):
        command.add_argument(
            "--episodes", type=int, default=ledger.EPISODES, help=f"per evaluation (default {ledger.EPISODES})"
        )
    dist = commands.add_parser("distances", help="squared distances between seeds, and from the amortized agents")
    dist.add_argument("--out", type=Path, help="also write the table as CSV here")
    return parser


def main(argv: list[str] | None = None) -> None:
    args = parser().parse_args(argv)
    torch.set_num_threads(1)  # the evaluations are small; one thread leaves the others to other work
    try:
        if args.command == "list":
            table = ledger.table(args.root)
            print(table.to_csv(index=False) if args.csv else table.to_string(index=False))
        elif args.command == "add":
            for out in ledger.add(args.runs, args.root, args.name):
                print(f"added {out}")
            ledger.evaluate(args.root, ledger.evaluation_settings(args.episodes))
        elif args.command == "evaluate":
            ledger.evaluate(args.root, ledger.evaluation_settings(args.episodes))
        else:
            table = ledger.distances(args.root)
            if args.out is not None:
                table.to_csv(args.out, index=False)
            print(table.to_string(index=False))
    except ConfigError as error:
        sys.exit(str(error))


if __name__ == "__main__":
    main()

"""``flexred regen`` (under construction)."""

from __future__ import annotations

import argparse

from models.errors import FlexredError


def register(subparsers) -> argparse.ArgumentParser:
    from reduction.cli import SUBCOMMANDS

    parser = subparsers.add_parser("regen", help=SUBCOMMANDS["regen"][1])
    parser.set_defaults(handler=run)
    return parser


def run(args: argparse.Namespace) -> int:
    raise FlexredError("'flexred regen' is not available yet")

"""The ``r4pin`` command line. Subcommands import their modules lazily, so
``r4pin --help`` is instant."""

from __future__ import annotations

import argparse
import sys


def _cmd_home(args: argparse.Namespace) -> int:
    from .home import home_table

    print(home_table(args.params))
    return 0


def _cmd_params(args: argparse.Namespace) -> int:
    from .params import R4Params

    path = R4Params().save(args.out)
    print(f"wrote the default parameters to {path}")
    return 0


def _cmd_urdf(args: argparse.Namespace) -> int:
    from .description import DEFAULT_DESCRIPTION_DIR, write_description
    from .params import R4Params

    params = R4Params.load(args.params) if args.params else R4Params()
    for path in write_description(args.out or DEFAULT_DESCRIPTION_DIR, params):
        print(f"wrote {path}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="r4pin", description="Model, simulate and control the R4 parallel robot.")
    parser.add_argument("--version", action="store_true", help="print the r4pin version and exit")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    p = sub.add_parser("home", help="the robot at home: joint angles, Jacobian, Cartesian inertia")
    p.add_argument("--params", help="TOML parameter file (default: the paper's robot)")
    p.set_defaults(func=_cmd_home)

    p = sub.add_parser("urdf", help="generate the URDF tree, SRDF and loop-closure file from the parameters")
    p.add_argument("--out", help="description folder (default: the repository's urdf/r4_description)")
    p.add_argument("--params", help="TOML parameter file (default: the paper's robot)")
    p.set_defaults(func=_cmd_urdf)

    p = sub.add_parser("params", help="write the default parameters as an editable TOML file")
    p.add_argument("--out", required=True, help="file to write")
    p.set_defaults(func=_cmd_params)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.version:
        from . import __version__

        print(__version__)
        return 0
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    from .errors import R4Error

    try:
        return args.func(args)
    except R4Error as exc:
        print(f"r4pin {args.command}: error: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

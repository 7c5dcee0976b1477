"""Command-line front end: ``walkswap COMMAND ...``.

Every user mistake raises a :class:`~walkswap.errors.WalkswapError`; ``main``
prints it as one line and returns 2.  ``--debug`` shows the traceback.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import walkswap
from walkswap.errors import InputError, WalkswapError

__all__ = ["main", "build_parser"]

EXIT_OK = 0
EXIT_USER_ERROR = 2
EXIT_INTERNAL = 1
EXIT_INTERRUPTED = 130


class _Parser(argparse.ArgumentParser):
    """argparse that raises instead of exiting, so usage errors exit 2 through main."""

    def error(self, message):
        raise _UsageError(self, message)


class _UsageError(Exception):
    def __init__(self, parser, message):
        self.parser = parser
        super().__init__(message)


def _add_common(p: argparse.ArgumentParser, *, top: bool = False) -> None:
    # Sub-commands must not reset what was given before the command name.
    default = False if top else argparse.SUPPRESS
    p.add_argument("-q", "--quiet", action="store_true", default=default,
                   help="no progress display")
    p.add_argument("--debug", action="store_true", default=default,
                   help="show tracebacks on errors")


def _add_input(p: argparse.ArgumentParser) -> None:
    p.add_argument("input", metavar="INPUT",
                   help="frame pattern (shot.####.exr, shot.%%04d.png, shot.@@@@.png) or movie file")
    p.add_argument("--frames", metavar="A-B", help="frame range to use, e.g. 1001-1120")
    p.add_argument("--allow-gaps", action="store_true",
                   help="skip missing frames instead of failing")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="walkswap",
                     description="Track a walking person in a fixed-camera shot and replace "
                                 "them with a CG character.")
    parser.add_argument("--version", action="version",
                        version=f"walkswap {walkswap.__version__}")
    _add_common(parser, top=True)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    p = sub.add_parser("plate", help="build the clean plate (background) of a shot",
                       description="Build the clean plate of a shot with a background model.")
    _add_input(p)
    p.add_argument("-o", "--output", required=True, metavar="PLATE",
                   help="output image (.exr linear half float, or .png 8-bit sRGB)")
    p.add_argument("--model", default="histogram-mode", metavar="NAME",
                   help="background model plugin (default: histogram-mode; see 'walkswap plugins')")
    p.add_argument("--option", action="append", default=[], metavar="KEY=VALUE",
                   help="background model option, repeatable")
    _add_common(p)
    p.set_defaults(func=_cmd_plate)

    p = sub.add_parser("matte", help="compute the walker's matte per frame",
                       description="Difference matte against a clean plate, cleaned up.")
    _add_input(p)
    p.add_argument("--plate", required=True, metavar="PLATE", help="clean plate image")
    p.add_argument("-o", "--output", required=True, metavar="PATTERN",
                   help="output pattern, e.g. out/matte.####.png (8-bit) or .exr (matte.A)")
    p.add_argument("--threshold", default=None, metavar="T",
                   help="colour distance threshold T_d in display units (0-1), or 'auto'")
    _add_common(p)
    p.set_defaults(func=_cmd_matte)

    p = sub.add_parser("plugins", help="list background models and matchers",
                       description="List installed plugins with their options and load errors.")
    _add_common(p)
    p.set_defaults(func=_cmd_plugins)

    p = sub.add_parser("demo", help="run the pipeline on the bundled sample shot",
                       description="Generate the bundled synthetic sample shot if missing and "
                                   "run the pipeline on it.")
    p.add_argument("-o", "--output", default="out/demo", metavar="DIR",
                   help="output directory (default: out/demo)")
    _add_common(p)
    p.set_defaults(func=_cmd_demo)
    return parser


# -- commands -------------------------------------------------------------------

def _progress(args, label, total):
    from walkswap.progress import Progress

    return Progress(label, total, enabled=None if not args.quiet else False)


def _open(args):
    from walkswap.io import open_sequence

    return open_sequence(args.input, frames=args.frames, allow_gaps=args.allow_gaps)


def run_plate(seq, output, *, model_name="histogram-mode", options=None, progress=None):
    """Build and write the clean plate of ``seq``; return the plate array."""
    from walkswap.background import build_plate
    from walkswap.io import write_image
    from walkswap.plugins import load_plugin

    cls = load_plugin("background", model_name)
    model = cls(**(options or {}))
    plate = build_plate(model, lambda: iter(seq), progress=progress)
    _check_output_dir(output)
    write_image(output, plate)
    return plate


def _check_output_dir(path):
    d = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(d):
        raise InputError("output directory does not exist", path=d)
    if not os.access(d, os.W_OK):
        raise InputError("output directory is not writable", path=d)


def _cmd_plate(args) -> int:
    from walkswap.plugins import parse_option_strings

    seq = _open(args)
    options = parse_option_strings(args.option, plugin=args.model)
    passes = 2
    t0 = time.monotonic()
    with _progress(args, "plate", len(seq) * passes) as bar:
        run_plate(seq, args.output, model_name=args.model, options=options, progress=bar)
    _say(args, f"wrote {args.output} ({len(seq)} frames, {args.model}, "
               f"{time.monotonic() - t0:.1f} s)")
    return EXIT_OK


def _parse_threshold(text):
    if text is None or text == "auto":
        return text
    try:
        value = float(text)
    except ValueError:
        raise InputError(f"--threshold: expected a number or 'auto', got {text!r}") from None
    if not 0 < value < 1:
        raise InputError(f"--threshold: must be between 0 and 1 (display units), got {value}")
    return value


def run_matte(seq, plate, output_pattern, *, threshold=None, progress=None):
    """Compute and write the matte of every frame; return {frame: path}."""
    from walkswap.io import frame_path, write_image
    from walkswap.matte import compute_matte

    written = {}
    for frame, image in seq:
        if image.shape[:2] != plate.shape[:2]:
            raise InputError(f"frame is {image.shape[1]}x{image.shape[0]} but the plate is "
                             f"{plate.shape[1]}x{plate.shape[0]}", path=seq.path(frame),
                             frame=frame)
        kwargs = {} if threshold is None else {"threshold": threshold}
        matte = compute_matte(image, plate, **kwargs)
        path = frame_path(output_pattern, frame)
        if path.lower().endswith(".exr"):
            write_image(path, matte.astype("float32"), channels=["matte.A"])
        else:
            write_image(path, matte.astype("float32"), bit_depth=8)
        written[frame] = path
        if progress is not None:
            progress(1)
    return written


def _cmd_matte(args) -> int:
    from walkswap.io import read_rgb

    threshold = _parse_threshold(args.threshold)
    seq = _open(args)
    if not os.path.exists(args.plate):
        raise InputError("plate not found", path=args.plate)
    plate = read_rgb(args.plate)
    _check_output_dir(args.output)
    with _progress(args, "matte", len(seq)) as bar:
        written = run_matte(seq, plate, args.output, threshold=threshold, progress=bar)
    _say(args, f"wrote {len(written)} mattes to {args.output}")
    return EXIT_OK


def _cmd_plugins(args) -> int:
    from walkswap.plugins import describe_plugins

    infos = describe_plugins()
    out = sys.stdout
    for kind in ("background", "matcher"):
        out.write(f"{kind} plugins:\n")
        for info in [i for i in infos if i.kind == kind]:
            dist = f"{info.distribution or '?'} {info.version or ''}".strip()
            status = "ok" if info.error is None else "BROKEN"
            out.write(f"  {info.name:<16} {status:<6} {dist}  ({info.target})\n")
            if info.error:
                out.write(f"      error: {info.error}\n")
            for oname, opt in info.options.items():
                default = getattr(opt, "default", opt)
                help_ = getattr(opt, "help", "")
                out.write(f"      --option {oname}={default!s:<10} {help_}\n")
    return EXIT_OK


def _cmd_demo(args) -> int:
    from walkswap.demo import run_demo

    run_demo(args.output, quiet=args.quiet)
    return EXIT_OK


def _say(args, text: str) -> None:
    if not args.quiet:
        print(text)


# -- entry point ----------------------------------------------------------------

def main(argv=None) -> int:
    """Run the CLI; returns the exit status (0 ok, 2 user error, 1 internal error)."""
    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in argv
    try:
        args = parser.parse_args(argv)
    except _UsageError as exc:
        exc.parser.print_usage(sys.stderr)
        print(f"walkswap: error: {exc}", file=sys.stderr)
        return EXIT_USER_ERROR
    except SystemExit as exc:  # --help / --version
        return int(exc.code or 0)
    if args.command is None:
        parser.print_help()
        return EXIT_USER_ERROR
    try:
        return args.func(args)
    except WalkswapError as exc:
        if debug:
            raise
        print(f"walkswap: error: {exc}", file=sys.stderr)
        return EXIT_USER_ERROR
    except KeyboardInterrupt:
        print("walkswap: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:
        return EXIT_OK


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

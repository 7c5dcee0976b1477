"""Command-line front end: ``walkswap COMMAND ...``.

This module only parses arguments, checks them (with :mod:`walkswap.validate`,
the checks the job file uses too) and calls the stage functions down in
their domain modules: :func:`walkswap.background.write_plate`,
:func:`walkswap.matte.write_mattes` / :func:`~walkswap.matte.read_mattes` /
:func:`~walkswap.matte.compute_mattes`, :func:`walkswap.match.track.fit_shot`,
:func:`walkswap.qc.write_track_qc`, :func:`walkswap.pipeline.run_job`,
:func:`walkswap.demo.run_demo`.  Nothing in walkswap imports it.  The heavy
modules (OpenCV, pyrender, SciPy) are imported by the commands that need
them, so ``walkswap --help`` starts quickly.

Every user mistake raises a :class:`~walkswap.errors.WalkswapError`; ``main``
prints it as one line and returns 2.  ``--debug`` shows the traceback.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
import time

import walkswap
from walkswap import logs
from walkswap.errors import InputError, WalkswapError
from walkswap.validate import (check_focal_px, check_fps, check_height_m, check_output_file,
                               check_output_parent, parse_threshold, plugin_passes)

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


class _VersionAction(argparse.Action):
    """``--version``: looks the version up only when asked (importlib.metadata is slow)."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS,
                 help="show the version and exit"):
        super().__init__(option_strings, dest=dest, default=default, nargs=0, help=help)

    def __call__(self, parser, namespace, values, option_string=None):
        parser._print_message(f"walkswap {walkswap.__version__}\n", sys.stdout)
        parser.exit()


def _add_common(p: argparse.ArgumentParser, *, top: bool = False) -> None:
    # Sub-commands must not reset what was given before the command name.
    default = False if top else argparse.SUPPRESS
    p.add_argument("-q", "--quiet", action="store_true", default=default,
                   help="no progress display, only warnings and errors on the console")
    p.add_argument("-v", "--verbose", action="count", default=0 if top else argparse.SUPPRESS,
                   help="also DEBUG lines (details of each stage)")
    p.add_argument("--log-file", metavar="PATH", default=None if top else argparse.SUPPRESS,
                   help="append every log line, time-stamped, to this file too")
    p.add_argument("--debug", action="store_true", default=default,
                   help="show tracebacks on errors")


def _add_input(p: argparse.ArgumentParser) -> None:
    p.add_argument("input", metavar="INPUT",
                   help="frame pattern (shot.####.exr, shot.%%04d.png, shot.@@@@.png) or movie file")
    p.add_argument("--frames", metavar="RANGE",
                   help="frames to use: 1001-1120, 1001-1120x2 (every 2nd), 1001,1005,1010-1020")
    p.add_argument("--allow-gaps", action="store_true",
                   help="skip missing frames instead of failing")
    p.add_argument("--input-colorspace", metavar="NAME",
                   help="the input's OCIO colour space, e.g. ACEScg or 'ARRI LogC3 (EI800)' "
                        "(config: $OCIO, else the built-in studio config; default: each "
                        "file's own tag, else sRGB for 8/16-bit and scene-linear Rec.709 "
                        "for float files)")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="walkswap",
                     description="Track a walking person in a fixed-camera shot and replace "
                                 "them with a CG character.")
    parser.add_argument("--version", action=_VersionAction)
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
                   help="colour distance threshold T_d, in perceptual (about sRGB) units "
                        "0-1 (default 0.08), or 'auto' to set it from the frame's noise")
    p.add_argument("--method", choices=("adaptive", "difference"), default="adaptive",
                   help="adaptive (default; docs/matte.md) or the plain difference matte")
    _add_common(p)
    p.set_defaults(func=_cmd_matte)

    p = sub.add_parser("track", help="fit the walker's motion and write the tracks JSON",
                       description="Fit the body model to the walker's matte over the whole "
                                   "sequence and write the joint tracks (tracks.json).")
    _add_input(p)
    p.add_argument("--matte", metavar="PATTERN",
                   help="matte sequence (default: computed with the default background model)")
    p.add_argument("--camera", metavar="FILE",
                   help="camera file (YAML, see docs/camera.md); estimated from the shot if absent")
    p.add_argument("--height-m", type=float, metavar="H", help="subject height in metres")
    p.add_argument("--focal-px", type=float, metavar="F",
                   help="focal length in pixels when no camera file is given")
    p.add_argument("--fps", type=float, metavar="FPS",
                   help="frame rate (default: a movie's own rate, else the camera file's, "
                        "else 25)")
    p.add_argument("--matcher", default="stepwise", metavar="NAME",
                   help="matcher plugin (default: stepwise; see 'walkswap plugins')")
    p.add_argument("--option", action="append", default=[], metavar="KEY=VALUE",
                   help="matcher option, repeatable")
    p.add_argument("--walker", type=int, metavar="N",
                   help="fit only walker N (1-based, in order of appearance); default: every "
                        "walker, one tracks file each")
    p.add_argument("-o", "--output", required=True, metavar="TRACKS",
                   help="output tracks file (.json); with several walkers each gets .wN "
                        "before .json (or put {walker} in the name)")
    p.add_argument("--qc", metavar="DIR",
                   help="also write QC images: model outline and joints over the plate per "
                        "frame, and a plot of the nine parameters (a folder wN per walker "
                        "when there are several)")
    _add_common(p)
    p.set_defaults(func=_cmd_track)

    p = sub.add_parser("export", help="write the tracked motion as BVH, glTF or USD, or the "
                                      "camera as .chan",
                       description="Export a tracks file as BVH (centimetres, y up), as a "
                                   "skinned, animated glTF 2.0 skeleton (.glb/.gltf), as USD "
                                   "(UsdSkel skeleton, avatar and camera), or its camera as a "
                                   "Nuke .chan; see docs/export.md.")
    p.add_argument("tracks", metavar="TRACKS", help="tracks file (.json) from 'walkswap track'")
    p.add_argument("--format", choices=("bvh", "gltf", "usd", "chan"), default=None,
                   help="output format (default: from the extension of -o: .bvh, .glb, .gltf, "
                        ".usda/.usd/.usdc, .chan)")
    p.add_argument("-o", "--output", required=True, metavar="FILE",
                   help="output file: .bvh, .glb / .gltf, .usda / .usd / .usdc (skeleton, "
                        "avatar and camera), or .chan (the camera, for Nuke)")
    p.add_argument("--names", choices=("walkswap", "mocap"), default="walkswap",
                   help="joint names: walkswap's (pelvis, hip_l, ...; default) or mocap "
                        "style (Hips, LeftUpLeg, ...) that retargeting tools recognise")
    p.add_argument("--avatar", metavar="RIG",
                   help="usd only: also bind this rig's meshes (.yaml) to the skeleton")
    _add_common(p)
    p.set_defaults(func=_cmd_export)

    p = sub.add_parser("render", help="render the avatar along a track (RGBA + depth)",
                       description="Pose the avatar of a rig file along a tracks file and "
                                   "render it through the tracked camera: EXR with R/G/B/A "
                                   "(premultiplied) and depth.Z (metres), or PNG RGBA "
                                   "(straight alpha); see docs/avatar.md.")
    p.add_argument("tracks", metavar="TRACKS", help="tracks file (.json) from 'walkswap track'")
    p.add_argument("--avatar", required=True, metavar="RIG",
                   help="rig file (.yaml), e.g. the default robot's, "
                        "walkswap/data/avatars/default/avatar.yaml in the package")
    p.add_argument("-o", "--output", required=True, metavar="PATTERN",
                   help="output pattern: avatar.####.exr or avatar.####.png")
    p.add_argument("--frames", metavar="RANGE",
                   help="plate frames to render: 1001-1120, 1001,1005 (default: all tracked)")
    p.add_argument("--resolution", metavar="WxH",
                   help="output size, e.g. 960x540 (default: the tracked camera's; same "
                        "aspect ratio)")
    _add_common(p)
    p.set_defaults(func=_cmd_render)

    p = sub.add_parser("plugins", help="list background models and matchers",
                       description="List installed plugins with their options and load errors.")
    _add_common(p)
    p.set_defaults(func=_cmd_plugins)

    p = sub.add_parser("run", help="run the whole pipeline from a job file",
                       description="Run plate, matte, track, occlusion, render and composite "
                                   "as a job file (YAML, see docs/jobfile.md) describes; "
                                   "stages that are up to date are skipped.  --stage/--frames "
                                   "run one frame chunk of a stage (a render farm's task); "
                                   "--scheduler runs the jobs' chunks on a Dask cluster "
                                   "(docs/farm.md).")
    p.add_argument("job", metavar="JOB", nargs="+", help="job file(s) (.yaml)")
    p.add_argument("--force", action="store_true",
                   help="rerun every stage, even those that are up to date")
    p.add_argument("--stage", metavar="NAME[,NAME]",
                   help="only these stages (their upstream stages must be done)")
    p.add_argument("--frames", metavar="A-B",
                   help="with --stage: only frames A to B (inclusive) of the per-frame "
                        "stages; for plate, write the range's partial statistics")
    p.add_argument("--scheduler", metavar="local|tcp://HOST:PORT",
                   help="run on Dask: 'local' (a cluster of --workers processes here) or a "
                        "scheduler's address (needs pip install walkswap[dask])")
    p.add_argument("--workers", type=int, default=2, metavar="N",
                   help="worker processes of --scheduler local (default 2)")
    p.add_argument("--chunk", type=int, metavar="N",
                   help="with --scheduler: frames per task of the per-frame stages and the "
                        "plate (default: one task per stage)")
    p.add_argument("--jobs", "-j", type=int, metavar="N",
                   help="worker processes for the frame chunks (default: the job's run.jobs, "
                        "else one per core; 1: all in this process); the outputs are the "
                        "same bytes whatever N")
    _add_common(p)
    p.set_defaults(func=_cmd_run)

    p = sub.add_parser("submit", help="submit a job file to a render farm (OpenCue)",
                       description="Build a job file's pipeline as a render-farm job: a "
                                   "layer per stage, per-frame stages in chunks of frames, "
                                   "each running 'walkswap run JOB --stage NAME [--frames "
                                   "A-B]'; see docs/farm.md.  Needs OpenCue's Python API: "
                                   "pip install 'walkswap[opencue]'.")
    p.add_argument("job", metavar="JOB",
                   help="job file (.yaml), on storage the farm's machines share")
    p.add_argument("--farm", choices=("opencue",), default="opencue",
                   help="the farm's queue (default and only one: opencue)")
    p.add_argument("--chunk", type=int, default=None, metavar="N",
                   help="frames per task of the per-frame stages (default: 32, the matte's segment length)")
    p.add_argument("--dry-run", action="store_true",
                   help="print the job spec (OpenCue's XML) instead of submitting it; "
                        "contacts no Cuebot")
    p.add_argument("--name", metavar="NAME",
                   help="the job's name (default: the job file's name)")
    p.add_argument("--show", metavar="SHOW", help="OpenCue show (default: $SHOW or "
                                                  "pyoutline's default_show)")
    p.add_argument("--shot", metavar="SHOT", help="OpenCue shot (default: $SHOT or "
                                                  "pyoutline's default_shot)")
    p.add_argument("--cuebot", metavar="HOST[:PORT]",
                   help="the Cuebot to submit to (default: OpenCue's config, e.g. "
                        "$CUEBOT_HOSTS)")
    p.add_argument("--pause", action="store_true", help="submit the job paused")
    p.add_argument("--walkswap", default="walkswap", metavar="COMMAND",
                   help="how the farm's machines run walkswap (default: walkswap)")
    _add_common(p)
    p.set_defaults(func=_cmd_submit)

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

    colorspace = None
    if args.input_colorspace is not None:
        from walkswap.io.colour_management import resolve_colorspace

        colorspace = resolve_colorspace(args.input_colorspace, what="--input-colorspace")
    return open_sequence(args.input, frames=args.frames, allow_gaps=args.allow_gaps,
                         colorspace=colorspace)


def _warn_few_plate_frames(n) -> None:
    from walkswap.background.base import few_frames_warning

    text = few_frames_warning(n)
    if text:
        logs.warning(f"walkswap: {text}")


def _cmd_plate(args) -> int:
    from walkswap.background import write_plate
    from walkswap.plugins import load_plugin, parse_option_strings

    seq = _open(args)
    options = parse_option_strings(args.option, plugin=args.model)
    passes = plugin_passes(load_plugin("background", args.model))
    t0 = time.monotonic()
    with _progress(args, "plate", len(seq) * passes) as bar:
        write_plate(seq, args.output, model=args.model, options=options, progress=bar)
    _warn_few_plate_frames(len(seq))
    _say(args, f"wrote {args.output} ({len(seq)} frames, {args.model}, "
               f"{time.monotonic() - t0:.1f} s)")
    return EXIT_OK


def _cmd_matte(args) -> int:
    from walkswap.io import frame_path, read_rgb
    from walkswap.matte import MatteOptions, read_noise, write_mattes

    threshold = parse_threshold(args.threshold, key="--threshold")
    seq = _open(args)
    if not os.path.exists(args.plate):
        raise InputError("plate not found", path=args.plate)
    plate = read_rgb(args.plate)
    frame_path(args.output, seq.frames[0])   # the pattern has a frame placeholder
    check_output_parent(args.output, create=True)
    with _progress(args, "matte", len(seq)) as bar:
        written = write_mattes(seq, plate, args.output,
                               options=MatteOptions(threshold=threshold, method=args.method),
                               noise=read_noise(args.plate, plate.shape), progress=bar)
    _say(args, f"wrote {len(written)} mattes to {args.output}")
    return EXIT_OK


def _cmd_track(args) -> int:
    from walkswap.camera_files import load_camera_file
    from walkswap.match.track import fit_walkers
    from walkswap.match.walkers import walker_path
    from walkswap.matte import compute_mattes, read_mattes
    from walkswap.plugins import create_plugin, parse_option_strings
    from walkswap.tracks import write_tracks

    seq = _open(args)
    options = parse_option_strings(args.option, plugin=args.matcher)
    height_m = check_height_m(args.height_m, key="--height-m")
    focal_px = check_focal_px(args.focal_px, camera_file=args.camera, key="--focal-px")
    fps = check_fps(args.fps, key="--fps")
    if args.walker is not None and args.walker < 1:
        raise InputError(f"--walker: walkers are numbered from 1, got {args.walker}")
    if not args.output.lower().endswith(".json"):
        raise InputError("tracks output must be a .json file", path=args.output)
    check_output_parent(args.output)
    camera = args.camera or None
    if camera is not None:
        load_camera_file(camera)  # a bad file fails before the long work
    # Load the matcher before the long work, so a bad name fails at once.
    create_plugin("matcher", args.matcher, options)
    if args.matte:
        with _progress(args, "matte", len(seq)) as bar:
            mattes = read_mattes(seq, args.matte, progress=bar)
    else:
        with _progress(args, "plate", None) as bar:
            _, mattes = compute_mattes(seq, progress=bar)
        _warn_few_plate_frames(len(seq))
    with _progress(args, "track", None) as bar:
        tracks = fit_walkers(seq, mattes=mattes, camera=camera, height_m=height_m,
                             focal_px=focal_px, fps=fps, matcher=args.matcher, options=options,
                             walkers=None if args.walker is None else [args.walker],
                             progress=bar)
    for track in tracks:
        info = track.walker or {}
        k, count = info.get("index", 1), info.get("count", 1)
        shown = 1 if args.walker is not None else count
        out = walker_path(args.output, k, shown)
        write_tracks(out, track)
        for w in track.summary.get("warnings", []):
            _say(args, f"note: {w}")
        _say(args, f"wrote {out}: {track.summary.get('message', '')}")
        if args.qc:
            from walkswap.qc import write_track_qc

            qc_dir = args.qc if shown == 1 else os.path.join(args.qc, f"w{k}")
            files = write_track_qc(qc_dir, seq, track, mattes)
            _say(args, f"wrote {len(files)} QC images to {qc_dir}")
    return EXIT_OK


def _parse_resolution(text):
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise InputError(f"--resolution: expected WIDTHxHEIGHT such as 960x540, got {text!r}") \
            from None
    if w < 1 or h < 1:
        raise InputError(f"--resolution: expected positive sizes, got {text!r}")
    return w, h


def _cmd_render(args) -> int:
    from walkswap.avatar import load_rig, render_sequence
    from walkswap.io import has_frame_placeholder, parse_frame_range
    from walkswap.tracks import read_tracks

    out = args.output
    if not has_frame_placeholder(out):
        raise InputError("output pattern has no frame number placeholder (use ####, @@@@ or "
                         "%04d)", path=out)
    check_output_file(out, create=True)
    width = height = None
    if args.resolution:
        width, height = _parse_resolution(args.resolution)
    track = read_tracks(args.tracks)
    rig = load_rig(args.avatar)
    frames = parse_frame_range(args.frames) if args.frames else None
    t0 = time.monotonic()
    n = len(frames) if frames is not None else len(track.frames)
    try:
        with _progress(args, "render", n) as bar:
            written = render_sequence(rig, track, out, frames=frames, width=width,
                                      height=height, progress=bar)
    except ValueError as exc:  # a resolution of another aspect ratio
        raise InputError(str(exc), path=args.tracks) from None
    _say(args, f"wrote {len(written)} frames to {out} ({time.monotonic() - t0:.1f} s)")
    return EXIT_OK


_EXPORT_EXTS = {"bvh": (".bvh",), "gltf": (".glb", ".gltf"), "usd": (".usda", ".usd", ".usdc"),
                "chan": (".chan",)}


def _cmd_export(args) -> int:
    from walkswap.tracks import read_tracks

    out = args.output
    ext = os.path.splitext(out)[1].lower()
    fmt = args.format or next((f for f, exts in _EXPORT_EXTS.items() if ext in exts), None)
    if fmt is None:
        raise InputError("cannot tell the export format from the extension; use .bvh, "
                         ".glb, .gltf, .usda or .chan, or give --format", path=out)
    if ext not in _EXPORT_EXTS[fmt]:
        raise InputError(f"{fmt} output must be a {' or '.join(_EXPORT_EXTS[fmt])} file",
                         path=out)
    check_output_parent(out)
    track = read_tracks(args.tracks)
    if fmt == "bvh":
        from walkswap.tracks.bvh import write_bvh as write
    elif fmt == "usd":
        from walkswap.tracks.usd import write_usd as write
    elif fmt == "chan":
        from walkswap.io.chan import write_track_chan as write
    else:
        from walkswap.tracks.gltf import write_gltf as write
    if args.avatar and fmt != "usd":
        raise InputError("--avatar is for --format usd", path=args.avatar)
    extra = {"avatar": args.avatar} if args.avatar else {}
    try:
        motion = write(out, track, naming=args.names, **extra)
    except InputError as exc:
        if exc.path is not None:
            raise
        raise InputError(exc.message, path=args.tracks) from None
    except OSError as exc:
        raise InputError(f"cannot write: {exc.strerror or exc}", path=out) from None
    for note in motion.notes:
        _say(args, f"note: {note}")
    first, last = int(motion.frames[0]), int(motion.frames[-1])
    step = f", every {motion.frame_step} frames" if motion.frame_step != 1 else ""
    zero = (f"BVH frame 0 is plate frame {first}" if fmt == "bvh"
            else "keyed at the plate's frame numbers")
    _say(args, f"wrote {out}: {motion.n_frames} frames (plate {first}-{last}{step}, "
               f"{motion.fps:g} fps); {zero}")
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
                setting = f"{oname}={default}"
                out.write(f"      --option {setting:<28} {help_}\n")
    return EXIT_OK


def _parse_frames(text) -> tuple:
    from walkswap.errors import InputError

    a, sep, b = text.strip().partition("-")
    try:
        first = int(a)
        last = int(b) if sep else first
    except ValueError:
        raise InputError(f"--frames: expected A-B (e.g. 1001-1024), got {text!r}") from None
    return first, last


def _cmd_run(args) -> int:
    from walkswap.errors import InputError
    from walkswap.jobfile import load_job
    from walkswap.pipeline import run_job

    stages = None if args.stage is None else [n.strip() for n in args.stage.split(",")
                                              if n.strip()]
    frames = None if args.frames is None else _parse_frames(args.frames)
    if frames is not None and stages is None:
        raise InputError("--frames needs --stage (the stages to run for those frames)")
    if args.jobs is not None and args.jobs < 1:
        raise InputError(f"--jobs: expected a number of worker processes from 1, got "
                         f"{args.jobs}")
    if args.jobs is not None and stages is not None:
        raise InputError("--jobs shares out a whole run: leave it out with --stage")
    if args.scheduler is not None:
        if args.jobs is not None:
            raise InputError("--jobs is for a run here: with --scheduler use --workers")
        if stages is not None:
            raise InputError("--stage and --frames run in this process: leave out --scheduler")
        from walkswap.farm.dask_runner import run_on_dask

        run_on_dask(args.job, scheduler=args.scheduler, workers=args.workers,
                    chunk=args.chunk, force=args.force,
                    log=print if not args.quiet else (lambda _text: None))
        return EXIT_OK
    if args.chunk is not None:
        raise InputError("--chunk needs --scheduler (a plain run does each stage whole)")
    for path in args.job:
        job = load_job(path)
        if stages is None:
            from walkswap.farm.pool import run_pool

            run_pool(job, jobs=args.jobs, force=args.force, progress=not args.quiet)
        else:
            run_job(job, stages=stages, frames=frames, force=args.force,
                    progress=not args.quiet)
    return EXIT_OK


def _cmd_submit(args) -> int:
    from walkswap.farm.opencue import (DEFAULT_CHUNK, build_outline, farm_layers, job_name,
                                       job_spec, launch)
    from walkswap.jobfile import load_job

    chunk = DEFAULT_CHUNK if args.chunk is None else args.chunk
    if chunk < 1:
        raise InputError(f"--chunk: expected at least 1 frame per task, got {chunk}")
    job = load_job(args.job)
    layers = farm_layers(job, chunk=chunk, executable=args.walkswap)
    for layer in layers:
        on = ", ".join(f"{n} ({k})" for n, k in layer.depends) or "nothing"
        logs.debug(f"layer {layer.name}: {len(layer.frames or (0,))} frame(s) in chunks of "
                   f"{layer.chunk}, after {on}: {' '.join(layer.command)}")
    ol = build_outline(layers, name=args.name or job_name(job), show=args.show,
                       shot=args.shot)
    if args.dry_run:
        sys.stdout.write(job_spec(ol, pause=args.pause) + "\n")
        return EXIT_OK
    jobs = launch(ol, cuebot=args.cuebot, pause=args.pause)
    names = ", ".join(j.name() for j in jobs) if jobs else ol.get_name()
    _say(args, f"submitted {names}: {len(layers)} layers, chunks of {chunk} frames")
    return EXIT_OK


def _cmd_demo(args) -> int:
    from walkswap.demo import run_demo

    run_demo(args.output, quiet=args.quiet)
    return EXIT_OK


def _say(args, text: str) -> None:
    """A result line (INFO): the console unless ``-q``, and the log file."""
    logs.info(text)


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
    with contextlib.ExitStack() as stack:
        try:
            log = stack.enter_context(logs.configured(verbose=args.verbose, quiet=args.quiet,
                                                      log_file=args.log_file))
        except WalkswapError as exc:        # the log file cannot be written
            print(f"walkswap: error: {exc}", file=sys.stderr)
            return EXIT_USER_ERROR
        try:
            log.debug(f"walkswap {args.command}: {' '.join(argv)}")
            return args.func(args)
        except WalkswapError as exc:
            if debug:
                raise
            log.error(f"walkswap: error: {exc}")
            return EXIT_USER_ERROR
        except KeyboardInterrupt:
            log.error("walkswap: interrupted")
            return EXIT_INTERRUPTED
        except BrokenPipeError:
            return EXIT_OK


def entry(argv=None) -> None:
    """The ``walkswap`` command: :func:`main`, then the process ends at once.

    Python's teardown after a command that loaded numba's compiled kernels
    takes 0.3-0.4 s (the compiled code's objects are destroyed one by one),
    a tenth of a short ``walkswap track``.  So once ``main`` has returned
    and no other thread runs, the exit handlers run (log files, temporary
    folders), the standard streams are flushed, and the process exits with
    ``main``'s status without the teardown.  An error escaping ``main``
    ends the process the usual way, with its traceback.
    """
    import atexit
    import threading

    code = main(argv)
    if threading.active_count() > 1 or not hasattr(atexit, "_run_exitfuncs"):
        sys.exit(code)
    try:
        atexit._run_exitfuncs()
    finally:
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except (OSError, ValueError):      # a closed pipe (walkswap ... | head)
                pass
        os._exit(code)


if __name__ == "__main__":  # pragma: no cover
    entry()

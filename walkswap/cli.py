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
    p.add_argument("--frames", metavar="RANGE",
                   help="frames to use: 1001-1120, 1001-1120x2 (every 2nd), 1001,1005,1010-1020")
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
    p.add_argument("--fps", type=float, metavar="FPS", help="frame rate (default: camera file or 25)")
    p.add_argument("--matcher", default="stepwise", metavar="NAME",
                   help="matcher plugin (default: stepwise; see 'walkswap plugins')")
    p.add_argument("--option", action="append", default=[], metavar="KEY=VALUE",
                   help="matcher option, repeatable")
    p.add_argument("-o", "--output", required=True, metavar="TRACKS",
                   help="output tracks file (.json)")
    p.add_argument("--qc", metavar="DIR",
                   help="also write QC images: model outline and joints over the plate per "
                        "frame, and a plot of the nine parameters")
    _add_common(p)
    p.set_defaults(func=_cmd_track)

    p = sub.add_parser("export", help="write the tracked motion as BVH or glTF for animators",
                       description="Export a tracks file as BVH (centimetres, y up) or as an "
                                   "animated glTF 2.0 skeleton (.glb/.gltf); see docs/export.md.")
    p.add_argument("tracks", metavar="TRACKS", help="tracks file (.json) from 'walkswap track'")
    p.add_argument("--format", choices=("bvh", "gltf"), default=None,
                   help="output format (default: from the extension of -o: .bvh, .glb, .gltf)")
    p.add_argument("-o", "--output", required=True, metavar="FILE",
                   help="output file: .bvh, or .glb / .gltf")
    p.add_argument("--names", choices=("walkswap", "mocap"), default="walkswap",
                   help="joint names: walkswap's (pelvis, hip_l, ...; default) or mocap "
                        "style (Hips, LeftUpLeg, ...) that retargeting tools recognise")
    _add_common(p)
    p.set_defaults(func=_cmd_export)

    p = sub.add_parser("render", help="render the avatar along a track (RGBA + depth)",
                       description="Pose the avatar of a rig file along a tracks file and "
                                   "render it through the tracked camera: EXR with avatar.R/G/"
                                   "B/A (premultiplied) and avatar.Z (metres), or PNG RGBA "
                                   "(straight alpha); see docs/avatar.md.")
    p.add_argument("tracks", metavar="TRACKS", help="tracks file (.json) from 'walkswap track'")
    p.add_argument("--avatar", required=True, metavar="RIG",
                   help="rig file (.yaml), e.g. samples/avatars/default/avatar.yaml")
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
                                   "stages that are up to date are skipped.")
    p.add_argument("job", metavar="JOB", help="job file (.yaml)")
    p.add_argument("--force", action="store_true",
                   help="rerun every stage, even those that are up to date")
    _add_common(p)
    p.set_defaults(func=_cmd_run)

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
    from walkswap.plugins import create_plugin

    model = create_plugin("background", model_name, options)
    _check_output(output)
    if progress is not None and hasattr(progress, "total"):
        # a model's passes may depend on its options (the instance knows)
        passes = getattr(model, "passes", 1)
        if isinstance(passes, int) and not isinstance(passes, bool) and passes >= 1:
            progress.total = len(seq) * passes
    step = None if progress is None else (lambda _frame: progress(1))
    plate = build_plate(model, lambda: iter(seq), progress=step)
    write_image(output, plate)
    from walkswap.background import plate_noise
    from walkswap.matte import write_noise

    write_noise(output, plate_noise(model, plate.shape))   # the adaptive matte's noise model
    return plate


def _check_output(path, *, exts=(".exr", ".png"), create=False):
    """Fail before the long work on an output that cannot be written."""
    if not path.lower().endswith(exts):
        raise InputError(f"unsupported output format; use one of {', '.join(exts)}", path=path)
    _check_output_dir(path, create=create)


def _check_output_dir(path, *, create=False):
    d = os.path.dirname(os.path.abspath(path))
    if create and not os.path.exists(d):
        try:
            os.makedirs(d, exist_ok=True)
        except OSError as exc:
            raise InputError(f"cannot create the output directory: {exc.strerror}",
                             path=d) from None
    if not os.path.isdir(d):
        raise InputError("output directory does not exist", path=d)
    if not os.access(d, os.W_OK):
        raise InputError("output directory is not writable", path=d)


def _cmd_plate(args) -> int:
    from walkswap.plugins import parse_option_strings

    from walkswap.plugins import load_plugin

    seq = _open(args)
    options = parse_option_strings(args.option, plugin=args.model)
    passes = int(getattr(load_plugin("background", args.model), "passes", 1) or 1)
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


def run_matte(seq, plate, output_pattern, *, threshold=None, progress=None, options=None,
              noise=None):
    """Compute and write the matte of every frame; return {frame: path}.

    ``options`` (MatteOptions) wins over ``threshold``; ``noise`` is the
    background model's per-pixel noise (walkswap.matte.read_noise).
    """
    from walkswap.io import frame_path, write_image
    from walkswap.matte import MatteOptions, MatteState

    if options is None:
        options = MatteOptions(threshold=threshold)
    state = MatteState(plate, noise=noise, options=options)
    written = {}
    for frame, image in seq:
        if image.shape[:2] != plate.shape[:2]:
            raise InputError(f"frame is {image.shape[1]}x{image.shape[0]} but the plate is "
                             f"{plate.shape[1]}x{plate.shape[0]}", path=seq.path(frame),
                             frame=frame)
        matte = state.matte(image)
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
    from walkswap.io import frame_path

    frame_path(args.output, seq.frames[0])   # the pattern has a frame placeholder
    _check_output_dir(args.output, create=True)
    from walkswap.matte import MatteOptions, read_noise

    options = MatteOptions(threshold=threshold, method=args.method)
    with _progress(args, "matte", len(seq)) as bar:
        written = run_matte(seq, plate, args.output, options=options, progress=bar,
                            noise=read_noise(args.plate, plate.shape))
    _say(args, f"wrote {len(written)} mattes to {args.output}")
    return EXIT_OK


def load_mattes(seq, matte_spec, *, progress=None):
    """Read the matte of every frame of ``seq`` from ``matte_spec`` (bool array)."""
    import numpy as np

    from walkswap.io import open_sequence

    mseq = open_sequence(matte_spec, frames=list(seq.frames))
    out = None
    for i, frame in enumerate(mseq.frames):
        mask = mseq.read_mask(frame)
        if out is None:
            out = np.zeros((len(seq),) + mask.shape, dtype=bool)
        if mask.shape != out.shape[1:]:
            raise InputError(f"matte is {mask.shape[1]}x{mask.shape[0]}, expected "
                             f"{out.shape[2]}x{out.shape[1]}", path=mseq.path(frame), frame=frame)
        out[i] = mask
        if progress is not None:
            progress(1)
    return out


def compute_mattes(seq, *, model_name="histogram-mode", progress=None):
    """Clean plate and mattes in memory (bool (N, H, W)), for ``track`` without --matte."""
    import numpy as np

    from walkswap.background import build_plate, plate_noise
    from walkswap.matte import MatteState
    from walkswap.plugins import create_plugin

    model = create_plugin("background", model_name)
    step = None if progress is None else (lambda _frame: progress(1))
    plate = build_plate(model, lambda: iter(seq), progress=step)
    state = MatteState(plate, noise=plate_noise(model, plate.shape))
    out = None
    for i, (frame, image) in enumerate(seq):
        m = state.matte(image)
        if out is None:
            out = np.zeros((len(seq),) + m.shape, dtype=bool)
        out[i] = m
        if progress is not None:
            progress(1)
    return plate, out


def run_track(seq, *, mattes, camera=None, height_m=None, focal_px=None, fps=None,
              matcher="stepwise", options=None, progress=None):
    """Complete the camera set-up from the mattes and fit the track.

    ``camera`` is a camera file path or an already loaded CameraSetup.
    """
    from walkswap.camera import CameraSetup, complete_setup, load_camera_file
    from walkswap.match.track import fit_track

    setup = camera
    if camera is not None and not isinstance(camera, CameraSetup):
        setup = load_camera_file(camera)
    h, w = mattes.shape[1:]
    try:
        setup, notes = complete_setup(setup, mattes, width=w, height=h, height_m=height_m,
                                      focal_px=focal_px, fps=fps)
    except InputError as exc:
        if exc.path is None and isinstance(camera, (str, os.PathLike)):
            raise InputError(exc.message, path=camera) from None
        raise
    source = {"pattern": seq.pattern}
    return fit_track(mattes, list(seq.frames), setup, matcher=matcher, options=options,
                     source=source, notes=notes, progress=progress)


def write_track_qc(directory, seq, track, mattes) -> list:
    """Per-frame overlays and the parameter plot; returns the files written."""
    from walkswap.body.model import PARAM_NAMES
    from walkswap.match.track import model_silhouettes
    from walkswap.qc import overlay_frame, plot_params

    os.makedirs(directory, exist_ok=True)
    written = []
    for i, ((frame, image), model) in enumerate(zip(seq, model_silhouettes(track))):
        j2 = {k: v[i] for k, v in (track.joints2d or {}).items()}
        img = overlay_frame(image, matte=mattes[i], model=model, joints2d=j2,
                            label=str(frame), score=float(track.scores[i]),
                            reason=track.reasons[i])
        path = os.path.join(directory, f"qc.{frame:04d}.png")
        _write_png_u8(path, img)
        written.append(path)
    plot = plot_params(track.frames, track.params, names=PARAM_NAMES,
                       title=f"{seq.pattern}: the nine parameters ({track.matcher.get('name')})")
    path = os.path.join(directory, "params.png")
    _write_png_u8(path, plot)
    written.append(path)
    return written


def _write_png_u8(path, rgb_u8) -> None:
    """An 8-bit sRGB image (already encoded) written atomically."""
    from walkswap.io import write_image
    from walkswap.io.color import srgb_to_linear

    write_image(path, srgb_to_linear(rgb_u8.astype("float32") / 255.0), bit_depth=8)


def _cmd_track(args) -> int:
    from walkswap.plugins import parse_option_strings
    from walkswap.tracks import write_tracks

    seq = _open(args)
    options = parse_option_strings(args.option, plugin=args.matcher)
    if args.height_m is not None and not 0.3 < args.height_m < 3.0:
        raise InputError(f"--height-m: {args.height_m} m is not a plausible height")
    if args.focal_px is not None and not args.focal_px > 0:
        raise InputError(f"--focal-px: must be positive, got {args.focal_px}")
    if args.focal_px is not None and args.camera:
        raise InputError("--focal-px is for shots without a camera file; the camera file "
                         "gives the focal length", path=args.camera)
    if not args.output.lower().endswith(".json"):
        raise InputError("tracks output must be a .json file", path=args.output)
    _check_output_dir(args.output)
    from walkswap.camera import load_camera_file

    camera = load_camera_file(args.camera) if args.camera else None
    # Load the matcher before the long work, so a bad name fails at once.
    from walkswap.plugins import create_plugin

    create_plugin("matcher", args.matcher, options)
    if args.matte:
        with _progress(args, "matte", len(seq)) as bar:
            mattes = load_mattes(seq, args.matte, progress=bar)
    else:
        with _progress(args, "plate", 3 * len(seq)) as bar:
            _, mattes = compute_mattes(seq, progress=bar)
    with _progress(args, "track", None) as bar:
        track = run_track(seq, mattes=mattes, camera=camera, height_m=args.height_m,
                          focal_px=args.focal_px, fps=args.fps, matcher=args.matcher,
                          options=options, progress=bar)
    write_tracks(args.output, track)
    for w in track.summary.get("warnings", []):
        _say(args, f"note: {w}")
    _say(args, f"wrote {args.output}: {track.summary.get('message', '')}")
    if args.qc:
        files = write_track_qc(args.qc, seq, track, mattes)
        _say(args, f"wrote {len(files)} QC images to {args.qc}")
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
    _check_output(out, create=True)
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


_EXPORT_EXTS = {"bvh": (".bvh",), "gltf": (".glb", ".gltf")}


def _cmd_export(args) -> int:
    from walkswap.tracks import read_tracks

    out = args.output
    ext = os.path.splitext(out)[1].lower()
    fmt = args.format or next((f for f, exts in _EXPORT_EXTS.items() if ext in exts), None)
    if fmt is None:
        raise InputError("cannot tell the export format from the extension; use .bvh, "
                         ".glb or .gltf, or give --format", path=out)
    if ext not in _EXPORT_EXTS[fmt]:
        raise InputError(f"{fmt} output must be a {' or '.join(_EXPORT_EXTS[fmt])} file",
                         path=out)
    _check_output_dir(out)
    track = read_tracks(args.tracks)
    if fmt == "bvh":
        from walkswap.tracks.bvh import write_bvh as write
    else:
        from walkswap.tracks.gltf import write_gltf as write
    try:
        motion = write(out, track, naming=args.names)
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
    zero = "BVH frame 0" if fmt == "bvh" else "animation time 0"
    _say(args, f"wrote {out}: {motion.n_frames} frames (plate {first}-{last}{step}, "
               f"{motion.fps:g} fps); {zero} is plate frame {first}")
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


def _cmd_run(args) -> int:
    from walkswap.jobfile import load_job
    from walkswap.pipeline import run_job

    job = load_job(args.job)
    run_job(job, force=args.force, progress=not args.quiet)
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

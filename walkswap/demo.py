"""``walkswap demo``: the whole pipeline on the bundled synthetic sample shot.

The sample shot (a side-on walk behind a pillar, rendered with known motion)
is generated on first use into ``<output>/shot`` and reused afterwards.
"""

from __future__ import annotations

import os
import sys
import time

from walkswap.errors import InputError

__all__ = ["DEMO_SHOT", "ensure_demo_shot", "run_demo"]

#: The sample shot: 1280x720, 100 frames from 1001, side-on, behind a pillar.
DEMO_SHOT = dict(n_frames=100, width=1280, height=720, first_frame=1001,
                 direction_deg=0.0, occluder=True, seed=7)


def ensure_demo_shot(directory, *, quiet=False) -> dict:
    """Generate the demo shot into ``directory`` unless it is already there."""
    from walkswap.testing import synthetic_walker

    marker = os.path.join(directory, "camera.yaml")
    paths = {"frames": os.path.join(directory, "frames", "shot.####.png"),
             "camera": marker}
    if os.path.exists(marker):
        return paths
    if not quiet:
        print(f"generating the sample shot in {directory} ...", flush=True)
    shot = synthetic_walker(**DEMO_SHOT)
    written = shot.write(directory, fmt="png")
    paths.update({k: v for k, v in written.items() if isinstance(v, str)})
    return paths


def default_avatar_path() -> str:
    """The default avatar's rig file in the source tree's samples/."""
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "samples" / "avatars" / "default" / "avatar.yaml"
    if not path.exists():
        raise InputError("the default avatar is missing (samples/avatars/default/avatar.yaml; "
                         "regenerate it with samples/avatars/make_default_avatar.py)",
                         path=str(path))
    return str(path)


def _render_and_composite(output, seq, track, mattes, plate, *, keep=(), quiet=False) -> dict:
    """Occlusion mask, avatar renders, contact shadow, composites, passes and the preview.

    ``keep``: list indices of the frames whose composite is returned (for
    the contact sheet) under ``composites``.
    """
    from walkswap.avatar import AvatarRenderer, load_rig
    from walkswap.composite import composite_frame, pass_layers
    from walkswap.io import frame_path, write_image, write_layers
    from walkswap.match.track import model_silhouettes
    from walkswap.occlusion import estimate_occlusion
    from walkswap.preview import MISSING_FFMPEG, PreviewWriter, find_ffmpeg
    from walkswap.progress import Progress
    from walkswap.shadow import ContactShadow

    occlusion = estimate_occlusion(plate, mattes, list(model_silhouettes(track)))
    occ_path = os.path.join(output, "occlusion.png")
    write_image(occ_path, occlusion)
    rig = load_rig(default_avatar_path())
    renderer = AvatarRenderer(rig, track)
    shadow = ContactShadow(rig, track)
    os.makedirs(os.path.join(output, "passes"), exist_ok=True)
    os.makedirs(os.path.join(output, "composite"), exist_ok=True)
    pattern = os.path.join(output, "passes", "walkswap.####.exr")
    png_pattern = os.path.join(output, "composite", "composite.####.png")
    preview_path = os.path.join(output, "preview.mp4")
    movie = None
    if find_ffmpeg() is None:
        print(MISSING_FFMPEG, file=sys.stderr, flush=True)
    else:
        h, w = plate.shape[:2]
        movie = PreviewWriter(preview_path, width=w, height=h, fps=float(track.setup.fps))
    composites = {}
    try:
        with Progress("render", len(seq), enabled=None if not quiet else False) as bar:
            for i, frame in enumerate(seq.frames):
                rgba, depth = renderer.render(i)
                sh = shadow.render(i)
                comp = composite_frame(plate, rgba, occlusion, shadow=sh)
                if i in keep:
                    composites[i] = comp[..., :3]
                write_layers(frame_path(pattern, frame),
                             pass_layers(composite=comp, cleanplate=plate, matte=mattes[i],
                                         avatar_rgba=rgba, avatar_z=depth, occlusion=occlusion,
                                         shadow=sh))
                write_image(frame_path(png_pattern, frame), comp[..., :3])
                if movie is not None:
                    movie.write(comp)
                bar(1)
    except BaseException:
        if movie is not None:
            movie.abort()
        raise
    if movie is not None:
        movie.close()
    return {"pattern": pattern, "png_pattern": png_pattern, "occlusion": occ_path,
            "composites": composites, "preview": preview_path if movie is not None else None}


def run_demo(output, *, quiet=False) -> dict:
    """The pipeline on the demo shot: plate, matte, track, occlusion, avatar, composite.

    Writes QC images, a contact sheet, per frame one multichannel EXR of
    passes (contact shadow included) plus a PNG of the composite, and
    ``preview.mp4`` where ffmpeg is installed.
    """
    import numpy as np

    from walkswap.cli import _write_png_u8, load_mattes, run_matte, run_plate, run_track
    from walkswap.cli import write_track_qc
    from walkswap.io import open_sequence
    from walkswap.progress import Progress
    from walkswap.qc import contact_sheet, matte_image, overlay_frame
    from walkswap.tracks import write_tracks

    os.makedirs(output, exist_ok=True)
    if not os.access(output, os.W_OK):
        raise InputError("output directory is not writable", path=output)
    t0 = time.monotonic()
    shot = ensure_demo_shot(os.path.join(output, "shot"), quiet=quiet)
    seq = open_sequence(shot["frames"])
    plate_path = os.path.join(output, "cleanplate.exr")
    with Progress("plate", 2 * len(seq), enabled=None if not quiet else False) as bar:
        plate = run_plate(seq, plate_path, progress=bar)
    os.makedirs(os.path.join(output, "matte"), exist_ok=True)
    matte_pattern = os.path.join(output, "matte", "matte.####.png")
    with Progress("matte", len(seq), enabled=None if not quiet else False) as bar:
        run_matte(seq, plate, matte_pattern, progress=bar)
    mattes = load_mattes(seq, matte_pattern)
    with Progress("track", None, enabled=None if not quiet else False) as bar:
        track = run_track(seq, mattes=mattes, camera=shot["camera"], progress=bar)
    tracks_path = os.path.join(output, "tracks.json")
    write_tracks(tracks_path, track)
    from walkswap.tracks.bvh import write_bvh

    bvh_path = os.path.join(output, "tracks.bvh")
    write_bvh(bvh_path, track)
    qc_dir = os.path.join(output, "qc")
    write_track_qc(qc_dir, seq, track, mattes)
    # contact sheet: plate frame, matte, model overlay for four frames
    picks = np.linspace(0, len(seq) - 1, 6).round().astype(int)[1:-1]
    rows = []
    for i in picks:
        frame = seq.frames[i]
        image = seq.read(frame)
        overlay = overlay_frame(image, matte=mattes[i], joints2d={k: v[i] for k, v in
                                                                   track.joints2d.items()},
                                label=str(frame), score=float(track.scores[i]))
        rows.append([overlay_frame(image, label=str(frame)), matte_image(mattes[i]), overlay])
    passes = _render_and_composite(output, seq, track, mattes, plate, keep=set(picks.tolist()),
                                   quiet=quiet)
    for row, i in zip(rows, picks):
        row.append(overlay_frame(passes["composites"][i], label=str(seq.frames[i])))
    sheet = contact_sheet(rows, labels=["plate", "matte", "model fit", "composite"],
                          title=f"walkswap demo: {len(seq)} frames, "
                                f"{track.summary.get('message', '')}")
    sheet_path = os.path.join(output, "contact_sheet.png")
    _write_png_u8(sheet_path, sheet)
    results = {"shot": shot["frames"], "cleanplate": plate_path, "matte": matte_pattern,
               "tracks": tracks_path, "bvh": bvh_path,
               "qc": os.path.join(qc_dir, "qc.####.png"),
               "passes": passes["pattern"], "composite": passes["png_pattern"],
               "occlusion": passes["occlusion"], "contact sheet": sheet_path}
    if passes["preview"] is not None:
        results["preview"] = passes["preview"]
    if not quiet:
        print(f"demo finished in {time.monotonic() - t0:.0f} s; results in {output}:")
        for key, value in results.items():
            print(f"  {key:<11} {value}")
    return results

"""Avatar rendering speed and edge quality at 1280x720 and 1920x1080, before and after.

Run: ``.venv/bin/python benchmarks/bench_render.py [--quick] [--out benchmarks/render_results.md]``

The track is the true motion of a synthetic walk (no matching involved);
the renderer is pyrender on Mesa's software EGL (llvmpipe) — this machine
has no GPU.  Timed: posing + drawing + reading back + the antialiasing box
filter + the depth conversion, per frame, after one warm-up frame; writing
files is not included.  All options run in the same process, one after the
other, so they see the same machine load (reported: other processes share
these cores).

Options:

- **before**: the renderer as it was (pyrender's own offscreen path: the
  whole frame drawn into its 4-sample framebuffer with multisampling off,
  resolved and read back as RGB; one pyrender primitive per part; numpy
  box filter), re-implemented here from the same meshes and lights;
- **after**: :class:`walkswap.avatar.AvatarRenderer` — only the avatar's
  box on screen is drawn (an off-centre projection), into walkswap's own
  single-sample framebuffer, one primitive per material posed on the CPU,
  OpenCV box filter; with ``crop=False`` for the whole frame;
- **MSAA 4x** (experiment, not an option of the renderer): the cropped
  scene drawn once per pixel into a 4-sample framebuffer, resolved by GL
  (in pyrender's gamma-encoded 8-bit colour) and un-premultiplied for
  decoding.  It has no exact depth: a resolve keeps one sample's.

Edge quality: mean absolute error of alpha (and of premultiplied linear
RGB) against a 4x4-supersampled render, over the pixels that are partly
covered in either image.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
REPO = Path(__file__).resolve().parents[1]
_DECODE = ((np.arange(256, dtype=np.float64) / 255.0) ** 2.2).astype(np.float32)


def _track(n):
    from walkswap.match.base import MatchResult
    from walkswap.match.track import result_to_track
    from walkswap.testing import synthetic_walker

    shot = synthetic_walker(n_frames=n, width=320, height=180, seed=0)
    result = MatchResult(params=np.array(shot.params), scores=np.ones(n),
                         reasons=(None,) * n, stance=tuple(shot.stance))
    return result_to_track(result, shot.frame_numbers, shot.setup,
                           matcher={"name": "truth", "options": {}, "version": None},
                           source={"pattern": None, "first_frame": shot.frame_numbers[0],
                                   "last_frame": shot.frame_numbers[-1], "width": 320,
                                   "height": 180, "fps": shot.setup.fps})


class Before:
    """The avatar renderer before the speed-up, for the baseline (same meshes, same lights)."""

    def __init__(self, rig, track, *, width, height, antialias):
        from walkswap.avatar import AvatarRenderer
        from walkswap.avatar import gl as _gl
        from walkswap.avatar.pose import part_transforms
        from walkswap.avatar.render import _baked, _look

        self._gl, self._pt = _gl, part_transforms
        self.new = AvatarRenderer(rig, track, width=width, height=height, antialias=antialias,
                                  crop=False)
        self.rig, self.track, self.ss = rig, track, antialias
        pyrender = self.new._pyrender
        transforms = part_transforms(rig, track, 0)
        self.new._build_scene(transforms)  # lights and camera; its batches are replaced
        scene = self.new.scene
        for node in list(scene.mesh_nodes):
            scene.remove_node(node)
        self.nodes = []
        for part, rigid, local in transforms:
            prims = []
            for piece in part.meshes:
                look = _look(part, piece)
                mesh = _baked(piece, local, look)
                kw = {}
                if look.texture is not None:
                    kw["baseColorTexture"] = pyrender.Texture(source=look.texture,
                                                              source_channels="RGB")
                mat = pyrender.MetallicRoughnessMaterial(
                    baseColorFactor=look.base, metallicFactor=look.metallic,
                    roughnessFactor=look.roughness, **kw)
                prims.append(pyrender.Primitive(
                    positions=np.asarray(mesh.vertices, np.float32),
                    normals=np.asarray(mesh.vertex_normals, np.float32),
                    texcoord_0=look.uv if look.texture is not None else None,
                    color_0=look.colours, indices=np.asarray(mesh.faces, np.uint32),
                    material=mat))
            self.nodes.append(scene.add(pyrender.Mesh(primitives=prims), pose=rigid))
        self.scene = scene

    def render(self, i):
        cam, hi, s = self.new.camera, self.new.hi, self.ss
        W, H = cam.width, cam.height
        for node, (_p, rigid, _l) in zip(self.nodes, self._pt(self.rig, self.track, i)):
            self.scene.set_pose(node, rigid)
        gl = self._gl.offscreen()
        gl.viewport_width, gl.viewport_height = hi.width, hi.height
        with self._gl.without_multisampling():
            colour, depth = gl.render(self.scene)
        rgba = np.zeros((H, W, 4), np.float32)
        zout = np.full((H, W), np.inf, np.float32)
        seen = depth > 0
        rows = np.flatnonzero(seen.any(axis=1))
        if rows.size == 0:
            return rgba, zout
        cols = np.flatnonzero(seen.any(axis=0))
        y0, y1 = rows[0] // s, rows[-1] // s + 1
        x0, x1 = cols[0] // s, cols[-1] // s + 1
        sl = (slice(y0 * s, y1 * s), slice(x0 * s, x1 * s))
        seen = seen[sl]
        lin = _DECODE[colour[sl][..., :3]]
        lin *= seen[..., None]
        z = np.where(seen, depth[sl], np.inf).astype(np.float32)
        h, w = y1 - y0, x1 - x0

        def blocks(a):
            return a.reshape((h, s, w, s) + a.shape[2:])

        out = rgba[y0:y1, x0:x1]
        out[..., :3] = blocks(lin).mean(axis=(1, 3), dtype=np.float32)
        out[..., 3] = blocks(seen.astype(np.float32)).mean(axis=(1, 3), dtype=np.float32)
        out[..., :3] = np.minimum(out[..., :3], out[..., 3:4])
        zout[y0:y1, x0:x1] = blocks(z).min(axis=(1, 3))
        return rgba, zout


class Msaa:
    """The experiment: the cropped scene into a 4-sample framebuffer, resolved by GL."""

    def __init__(self, rig, track, *, width, height):
        from walkswap.avatar import AvatarRenderer
        from walkswap.avatar import gl as _gl
        from walkswap.avatar.pose import part_transforms

        self._gl, self._pt = _gl, part_transforms
        self.r = AvatarRenderer(rig, track, width=width, height=height, antialias=1)
        self.r.render(0)

    def render(self, i):
        r = self.r
        cam = r.camera
        transforms = self._pt(r.rig, r.track, i)
        x0, y0, x1, y1 = r._region(transforms)
        for batch in r._batches:
            batch.pose([t[1] for t in transforms])
        r._cam.cx = r.hi.principal[0] + 0.5 - x0
        r._cam.cy = r.hi.principal[1] + 0.5 - y0
        colour, window = self._gl.render_image(self._gl.offscreen(), r.scene, x1 - x0, y1 - y0,
                                               samples=4, prepare=r._upload)
        c = colour.astype(np.float32) / 255.0
        a = np.round(c[..., 3:4] * 4) / 4
        with np.errstate(invalid="ignore", divide="ignore"):
            lin = np.where(a > 0, np.clip(c[..., :3] / a, 0, 1) ** 2.2 * a, 0.0)
        rgba = np.zeros((cam.height, cam.width, 4), np.float32)
        rgba[y0:y1, x0:x1, :3] = lin
        rgba[y0:y1, x0:x1, 3] = a[..., 0]
        return rgba, None


def _fps(renderer, n):
    renderer.render(0)  # warm-up: scene, buffers, shaders
    c0, t0 = time.process_time(), time.perf_counter()
    frames = [renderer.render(i)[0] for i in range(1, n + 1)]
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    return n / wall, 1000 * cpu / n, frames


def _edge_error(frames, refs):
    ea = ec = npx = 0.0
    for o, rf in zip(frames, refs):
        edge = ((rf[..., 3] > 0) & (rf[..., 3] < 1)) | ((o[..., 3] > 0) & (o[..., 3] < 1))
        ea += np.abs(o[..., 3] - rf[..., 3])[edge].sum()
        ec += np.abs(o[..., :3] - rf[..., :3])[edge].mean(axis=-1).sum()
        npx += edge.sum()
    return ea / npx, ec / npx


def main(argv=None) -> int:
    from _machine import machine

    from walkswap.avatar import AvatarRenderer, default_rig_path, load_rig

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="8 frames, 1280x720 only")
    ap.add_argument("--out", help="write the markdown section here")
    args = ap.parse_args(argv)
    n = 8 if args.quick else 20
    track = _track(n + 1)
    rigs = {"default": load_rig(default_rig_path()),
            "mannequin": load_rig(REPO / "samples" / "avatars" / "mannequin" / "rig.yaml")}
    sizes = [(1280, 720)] + ([] if args.quick else [(1920, 1080)])
    load0 = os.getloadavg()[0]
    rows, quality = [], []
    for w, h in sizes:
        rig = rigs["default"]
        refs = None
        if (w, h) == (1280, 720):
            ref = AvatarRenderer(rig, track, width=w, height=h, antialias=4)
            refs = [ref.render(i)[0] for i in range(1, n + 1)]
        options = [
            ("before", "2x2 supersampling (old default)", "default",
             lambda r=rig: Before(r, track, width=w, height=h, antialias=2)),
            ("before", "none", "default",
             lambda r=rig: Before(r, track, width=w, height=h, antialias=1)),
            ("after", "2x2 supersampling (default)", "default",
             lambda r=rig: AvatarRenderer(r, track, width=w, height=h)),
            ("after", "2x2 supersampling", "mannequin",
             lambda: AvatarRenderer(rigs["mannequin"], track, width=w, height=h)),
            ("after", "none", "default",
             lambda r=rig: AvatarRenderer(r, track, width=w, height=h, antialias=1)),
            ("after, whole frame (crop=False)", "2x2 supersampling", "default",
             lambda r=rig: AvatarRenderer(r, track, width=w, height=h, crop=False)),
            ("experiment", "MSAA 4x", "default",
             lambda r=rig: Msaa(r, track, width=w, height=h)),
        ]
        for when, aa, avatar, make in options:
            fps, cpu, frames = _fps(make(), n)
            rows.append((w, h, when, aa, avatar, fps, cpu))
            print(f"{w}x{h} {when:32s} {aa:32s} {avatar:9s} {fps:6.1f} frames/s "
                  f"({cpu:.0f} ms CPU/frame)", flush=True)
            if refs is not None and avatar == "default" and not when.startswith("after,"):
                quality.append((when, aa, *_edge_error(frames, refs)))
    load1 = os.getloadavg()[0]
    m = machine()
    md = ["## Avatar rendering (benchmarks/bench_render.py)", "",
          f"Machine: {m['cpu']}, {m['cores']} cores, {m['ram']} RAM, {m['os']}; Python "
          f"{m['python']}. pyrender on Mesa EGL (llvmpipe, software: no GPU). Load average "
          f"(1 min) {load0:.1f} at the start, {load1:.1f} at the end: other processes "
          "shared the cores, so compare rows with each other rather than with other runs.",
          "",
          "Command: `.venv/bin/python benchmarks/bench_render.py"
          f"{' --quick' if args.quick else ''}` ({n} frames of a synthetic walk; posing, drawing, read-back, box filter and depth "
          "conversion timed; file writing not). *before*: the renderer before the speed-up "
          "(whole frame, pyrender's framebuffer and read-back, a primitive per part, numpy "
          "filter), re-implemented in the script; *after*: `AvatarRenderer` (only the "
          "avatar's box drawn, own framebuffer, a primitive per material, OpenCV filter). "
          "CPU: process time per frame, llvmpipe's threads included.", "",
          "| size | renderer | antialiasing | avatar | frames/s | CPU ms/frame |",
          "|---|---|---|---|---:|---:|"]
    md += [f"| {w}x{h} | {when} | {aa} | {avatar} | {fps:.1f} | {cpu:.0f} |"
           for w, h, when, aa, avatar, fps, cpu in rows]
    if quality:
        md += ["", "Edge quality at 1280x720 (default avatar), against a 4x4-supersampled "
               "render: mean absolute error over partly covered pixels.", "",
               "| renderer | antialiasing | alpha error | RGB error |", "|---|---|---:|---:|"]
        md += [f"| {when} | {aa} | {ea:.4f} | {ec:.4f} |" for when, aa, ea, ec in quality]
    md += ["", "Goal: 15 frames/s at 1280x720 with the default 2x2 supersampling."]
    if args.out:
        Path(args.out).write_text("\n".join(md) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    sys.exit(main())

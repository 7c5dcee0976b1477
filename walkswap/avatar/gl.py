"""The one offscreen OpenGL renderer of the process (pyrender over EGL).

pyrender's EGL contexts share one display, and deleting *any*
``OffscreenRenderer`` terminates that display for every other renderer in
the process.  So walkswap keeps a single renderer that it never deletes:
every caller (the avatar renderer, the synthetic test shots) borrows it,
sets its viewport to the size it needs and renders.  When someone else's
deletion has killed the display anyway, :func:`forget_offscreen` drops the
dead renderer and the next :func:`offscreen` call builds a fresh one
(callers must then rebuild their scenes: GL objects died with the display).

One renderer rather than one per size: a never-deleted renderer per size
would leak a GL context for every resolution a process ever uses, and
pyrender resizes its framebuffer when the viewport changes.
"""

from __future__ import annotations

import contextlib
import os

import numpy as np

from walkswap.errors import RenderError

__all__ = ["import_pyrender", "offscreen", "forget_offscreen", "without_multisampling",
           "render_image", "EGL_HINT", "LINEAR_OUTPUT"]

#: What to tell a user whose machine cannot make an EGL context.
EGL_HINT = ("headless rendering needs EGL: install the Debian packages libegl1 "
            "libegl-mesa0 libgl1-mesa-dri (or the GPU vendor's EGL) and set "
            "PYOPENGL_PLATFORM=egl")

_GL = {"renderer": None}

#: pyrender's last line of ``mesh.frag``: gamma 1/2.2 and a clamp to [0, 1].
_GAMMA_LINE = ("frag_color = clamp(vec4(pow(color.xyz, vec3(1.0/2.2)), "
               "color.a * base_color.a), 0.0, 1.0);")
#: What walkswap's float render writes instead: the shader's scene-linear
#: radiance as computed (no gamma, no upper clamp: highlights may exceed 1),
#: negative rounding cut at 0, alpha in [0, 1].
LINEAR_OUTPUT = ("frag_color = vec4(max(color.xyz, vec3(0.0)), "
                 "clamp(color.a * base_color.a, 0.0, 1.0));")


def _linear_program_cache():
    """A pyrender shader cache whose ``mesh.frag`` writes scene-linear colour.

    pyrender's PBR shader computes the lighting in linear light (base
    colours and vertex colours linear, sRGB textures decoded) and only its
    last line encodes the result with gamma 1/2.2 and clamps it for an 8-bit
    buffer; that line is replaced by :data:`LINEAR_OUTPUT`.  Everything else
    (lights, BRDF, defines) is pyrender's own.
    """
    from pyrender.shader_program import ShaderProgram, ShaderProgramCache

    class LinearProgram(ShaderProgram):
        def _load(self, shader_filename):
            text = super()._load(shader_filename)
            if os.path.basename(shader_filename) == "mesh.frag":
                if _GAMMA_LINE not in text:
                    raise RenderError("this pyrender's mesh.frag has no gamma line to replace "
                                      "for walkswap's float render (pyrender version "
                                      "not supported)")
                text = text.replace(_GAMMA_LINE, LINEAR_OUTPUT)
            return text

    class LinearCache(ShaderProgramCache):
        def get_program(self, vertex_shader, fragment_shader, geometry_shader=None,
                        defines=None):
            import OpenGL.contextdata

            defines = {} if defines is None else defines
            names = [os.path.basename(fn) for fn in (vertex_shader, fragment_shader,
                                                     geometry_shader) if fn is not None]
            key = tuple([OpenGL.contextdata.getContext()]
                        + sorted([(n, 1) for n in names] + list(defines.items())))
            if key not in self._program_cache:
                join = lambda fn: None if fn is None else os.path.join(  # noqa: E731
                    self.shader_dir, fn)
                self._program_cache[key] = LinearProgram(
                    vertex_shader=join(vertex_shader), fragment_shader=join(fragment_shader),
                    geometry_shader=join(geometry_shader), defines=defines)
            return self._program_cache[key]

    return LinearCache()


def import_pyrender(purpose: str = "rendering"):
    """Import pyrender for headless use (``PYOPENGL_PLATFORM=egl`` unless set).

    Parameters
    ----------
    purpose : str
        Named in the error message, e.g. ``"the synthetic shot"``.

    Raises
    ------
    RenderError
        pyrender (or PyOpenGL under it) cannot be imported.
    """
    os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
    try:
        import pyrender
    except Exception as exc:  # pyrender raises many kinds when no GL is available
        raise RenderError(f"cannot import pyrender for {purpose}: {exc}; {EGL_HINT}") from None
    return pyrender


def offscreen(pyrender=None):
    """The shared ``pyrender.OffscreenRenderer``; set its viewport before rendering.

    Raises
    ------
    RenderError
        No offscreen OpenGL (EGL) context can be created.
    """
    gl = _GL["renderer"]
    if gl is None:
        if pyrender is None:
            pyrender = import_pyrender()
        try:
            gl = pyrender.OffscreenRenderer(16, 16)
        except Exception as exc:
            raise RenderError(f"cannot create an offscreen renderer: {exc}; {EGL_HINT}") \
                from None
        _GL["renderer"] = gl
    return gl


def forget_offscreen(gl) -> None:
    """Drop a renderer whose EGL display died (the next :func:`offscreen` makes a new one)."""
    if _GL["renderer"] is gl:
        _GL["renderer"] = None
    # its display is gone; without a platform pyrender's __del__ cannot
    # terminate the display that a newer context shares
    gl._platform = None
    gl._renderer = None


@contextlib.contextmanager
def without_multisampling():
    """Render without pyrender's 4x MSAA inside the block.

    pyrender enables ``GL_MULTISAMPLE`` for every colour pass; swapping its
    module's ``glEnable`` for the duration of our render calls turns that
    into a ``glDisable`` (multisampling is on by default in GL, so skipping
    the call is not enough).  Callers antialias by supersampling instead,
    which keeps coverage exact; other renderers in the process are not
    touched.
    """
    import pyrender.renderer as pr

    original = pr.glEnable
    multisample = pr.GL_MULTISAMPLE

    def gl_enable(cap):
        if cap == multisample:
            pr.glDisable(cap)
        else:
            original(cap)

    pr.glEnable = gl_enable
    try:
        yield
    finally:
        pr.glEnable = original


class _Target:
    """walkswap's own framebuffer on the shared context, grown as needed, never shrunk.

    pyrender's offscreen path always draws into a 4-sample framebuffer of
    exactly the viewport's size (re-made at every size change), resolves it
    and reads it back as RGB, then converts the whole depth buffer in numpy.
    Drawing into our own framebuffer instead lets a caller draw a small
    region (a crop round the avatar) of varying size without re-allocating,
    choose 1 or N samples, read back only that region, and skip the depth.
    """

    def __init__(self, samples: int, linear: bool = False):
        self.samples = samples
        self.linear = linear
        self.size = (0, 0)
        self.fbos = []
        self.rbs = []
        self.colour = self.depth = None

    def ensure(self, width: int, height: int) -> None:
        from OpenGL import GL

        if width <= self.size[0] and height <= self.size[1]:
            return
        # a little headroom: a walker's crop changes size every frame
        w = -(-max(width, self.size[0]) // 64) * 64
        h = -(-max(height, self.size[1]) // 64) * 64
        self.release()

        colour_format = GL.GL_RGBA32F if self.linear else GL.GL_RGBA8

        def fbo(samples):
            cb, db = GL.glGenRenderbuffers(2)
            for rb, fmt in ((cb, colour_format), (db, GL.GL_DEPTH_COMPONENT24)):
                GL.glBindRenderbuffer(GL.GL_RENDERBUFFER, rb)
                if samples > 1:
                    GL.glRenderbufferStorageMultisample(GL.GL_RENDERBUFFER, samples, fmt, w, h)
                else:
                    GL.glRenderbufferStorage(GL.GL_RENDERBUFFER, fmt, w, h)
            fb = GL.glGenFramebuffers(1)
            GL.glBindFramebuffer(GL.GL_FRAMEBUFFER, fb)
            GL.glFramebufferRenderbuffer(GL.GL_FRAMEBUFFER, GL.GL_COLOR_ATTACHMENT0,
                                         GL.GL_RENDERBUFFER, cb)
            GL.glFramebufferRenderbuffer(GL.GL_FRAMEBUFFER, GL.GL_DEPTH_ATTACHMENT,
                                         GL.GL_RENDERBUFFER, db)
            status = GL.glCheckFramebufferStatus(GL.GL_FRAMEBUFFER)
            self.fbos.append(fb)
            self.rbs += [cb, db]
            if status != GL.GL_FRAMEBUFFER_COMPLETE:
                raise RuntimeError(f"incomplete framebuffer ({samples} samples, {w}x{h}): "
                                   f"status 0x{int(status):x}")
            return fb

        self.draw = fbo(self.samples)
        self.read = fbo(1) if self.samples > 1 else self.draw
        self.size = (w, h)
        self.colour = np.empty(w * h * 4, np.float32 if self.linear else np.uint8)
        self.depth = np.empty(w * h, np.float32)

    def release(self) -> None:
        from OpenGL import GL

        if self.fbos:
            GL.glDeleteFramebuffers(len(self.fbos), self.fbos)
            GL.glDeleteRenderbuffers(len(self.rbs), self.rbs)
        self.fbos, self.rbs = [], []
        self.size = (0, 0)


def render_image(gl, scene, width: int, height: int, *, samples: int = 1,
                 depth: bool = True, prepare=None, linear: bool = False):
    """Render ``scene`` at ``width`` x ``height`` into walkswap's own framebuffer.

    The scene's camera projection is computed by pyrender for this
    viewport size (so an ``IntrinsicsCamera`` whose principal point is
    shifted by a crop's corner renders that crop).  pyrender's shaders,
    lights and scene handling are used unchanged; only its framebuffer and
    read-back are replaced, for this call only.

    Parameters
    ----------
    gl : pyrender.OffscreenRenderer
        The shared renderer (:func:`offscreen`).
    scene : pyrender.Scene
    width, height : int
        Image size in pixels.
    samples : int
        1: no multisampling (every pixel is one sample of the scene);
        more: an MSAA framebuffer of that many samples, resolved (averaged)
        before reading.
    depth : bool
        Read the depth buffer too.
    prepare : callable, optional
        Called without arguments just before drawing, with the context
        current and the scene's meshes in it (to update vertex buffers).
    linear : bool
        Draw into a 32-bit float colour buffer with pyrender's mesh shader
        writing its scene-linear result unencoded and unclamped above
        (:data:`LINEAR_OUTPUT`); default False: pyrender's own 8-bit,
        gamma-encoded output.

    Returns
    -------
    colour : (height, width, 4) uint8 or float32 ndarray
        The shader's output, top row first: with ``linear`` false
        pyrender's gamma-1/2.2-encoded 8-bit RGB, else float32 scene-linear
        RGB; alpha 1 where an opaque surface was drawn, 0 elsewhere.  A view
        into a buffer that the next call overwrites.
    window_depth : (height, width) float32 ndarray or None
        The depth buffer's window values in [0, 1] (1: nothing drawn), top
        row first; None when ``depth`` is false.  Also a reused buffer.
    """
    from OpenGL import GL

    width, height, samples = int(width), int(height), int(samples)
    targets = getattr(gl, "_walkswap_targets", None)
    if targets is None:
        targets = gl._walkswap_targets = {}
    renderer = gl._renderer
    out = {}

    def configure(flags):
        target = targets.get((samples, linear))
        if target is None:
            target = targets[samples, linear] = _Target(samples, linear)
        target.ensure(width, height)
        out["target"] = target
        GL.glBindFramebuffer(GL.GL_DRAW_FRAMEBUFFER, target.draw)
        GL.glViewport(0, 0, width, height)
        # the scissor keeps pyrender's glClear to the region we read back
        GL.glEnable(GL.GL_SCISSOR_TEST)
        out["scissor"] = True
        GL.glScissor(0, 0, width, height)
        GL.glEnable(GL.GL_DEPTH_TEST)
        GL.glDepthMask(GL.GL_TRUE)
        GL.glDepthFunc(GL.GL_LESS)
        GL.glDepthRange(0.0, 1.0)
        if prepare is not None:
            prepare()

    def read(scene, flags):
        target = out["target"]
        if target.samples > 1:
            GL.glBindFramebuffer(GL.GL_READ_FRAMEBUFFER, target.draw)
            GL.glBindFramebuffer(GL.GL_DRAW_FRAMEBUFFER, target.read)
            bits = GL.GL_COLOR_BUFFER_BIT | (GL.GL_DEPTH_BUFFER_BIT if depth else 0)
            GL.glBlitFramebuffer(0, 0, width, height, 0, 0, width, height, bits, GL.GL_NEAREST)
        GL.glDisable(GL.GL_SCISSOR_TEST)
        out["scissor"] = False
        GL.glBindFramebuffer(GL.GL_READ_FRAMEBUFFER, target.read)
        GL.glPixelStorei(GL.GL_PACK_ALIGNMENT, 1)
        n = width * height
        colour = target.colour[:4 * n]
        GL.glReadPixels(0, 0, width, height, GL.GL_RGBA,
                        GL.GL_FLOAT if target.linear else GL.GL_UNSIGNED_BYTE, array=colour)
        colour = colour.reshape(height, width, 4)[::-1]
        z = None
        if depth:
            z = target.depth[:n]
            GL.glReadPixels(0, 0, width, height, GL.GL_DEPTH_COMPONENT, GL.GL_FLOAT, array=z)
            z = z.reshape(height, width)[::-1]
        GL.glBindFramebuffer(GL.GL_FRAMEBUFFER, 0)
        return colour, z

    def sorted_nodes(scene):
        # pyrender sorts the meshes by their node's distance to the camera,
        # ties in the order of a set (of id-hashed nodes: different in every
        # process); where two surfaces tie in depth the drawing order picks
        # the pixel, so order by name to make every render reproducible
        return sorted(scene.mesh_nodes,
                      key=lambda n: (bool(n.mesh.is_transparent), n.name or ""))

    gl.viewport_width, gl.viewport_height = width, height
    linear = bool(linear)
    own_cache = renderer._program_cache
    if linear:
        cache = getattr(gl, "_walkswap_linear_shaders", None)
        if cache is None:
            cache = gl._walkswap_linear_shaders = _linear_program_cache()
        renderer._program_cache = cache
    # instance attributes shadow pyrender's methods for this one call
    renderer._configure_forward_pass_viewport = configure
    renderer._read_main_framebuffer = read
    renderer._sorted_mesh_nodes = sorted_nodes
    try:
        return gl.render(scene)
    finally:
        renderer._program_cache = own_cache
        del renderer._configure_forward_pass_viewport
        del renderer._read_main_framebuffer
        del renderer._sorted_mesh_nodes
        if out.get("scissor"):
            # failed half-way: pyrender's own renders must not inherit the scissor
            with contextlib.suppress(Exception):
                gl._platform.make_current()
                GL.glDisable(GL.GL_SCISSOR_TEST)
                gl._platform.make_uncurrent()


def stable_node(pyrender, name: str, **kwargs):
    """A pyrender ``Node`` whose hash is fixed by its name.

    pyrender keeps lights and meshes in sets and iterates them in the
    shader's order: with nodes hashed by identity that order changes from
    process to process, and so do the last bits of a sum of lights.  A hash
    from the name makes the order, and every pixel, reproducible.
    """
    import zlib

    cls = _STABLE_NODE_CLASSES.get(pyrender.Node)
    if cls is None:
        cls = type("StableNode", (pyrender.Node,),
                   {"__hash__": lambda self: zlib.crc32(self.name.encode()),
                    "__eq__": lambda self, other: self is other})
        _STABLE_NODE_CLASSES[pyrender.Node] = cls
    return cls(name=name, **kwargs)


_STABLE_NODE_CLASSES = {}

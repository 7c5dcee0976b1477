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

from walkswap.errors import RenderError

__all__ = ["import_pyrender", "offscreen", "forget_offscreen", "without_multisampling",
           "EGL_HINT"]

#: What to tell a user whose machine cannot make an EGL context.
EGL_HINT = ("headless rendering needs EGL: install the Debian packages libegl1 "
            "libegl-mesa0 libgl1-mesa-dri (or the GPU vendor's EGL) and set "
            "PYOPENGL_PLATFORM=egl")

_GL = {"renderer": None}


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

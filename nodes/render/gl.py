"""The only place a GL context is made: a glfw window with a display, else EGL headless."""

from __future__ import annotations

import os
import warnings
from dataclasses import dataclass
from typing import Any

import moderngl

MODES = ("window", "headless", "auto")
GL_VERSION = 330


class GLUnavailable(RuntimeError):
    """No OpenGL context of the requested kind could be made here."""


@dataclass
class Surface:
    """A GL context and, in window mode, the glfw window that owns it.

    Attributes
    ----------
    ctx : moderngl.Context
    mode : str
        "window" or "headless" (what "auto" chose).
    window : glfw window handle or None
    """

    ctx: moderngl.Context
    mode: str
    window: Any = None

    def should_close(self) -> bool:
        """True once the window's close button was pressed (never for headless)."""
        if self.window is None:
            return False
        import glfw

        return bool(glfw.window_should_close(self.window))

    def swap(self) -> None:
        """Show the frame drawn to ``ctx.screen``, handle pending window events, and fit the
        screen's viewport to the window (it may have been resized)."""
        if self.window is not None:
            import glfw

            glfw.swap_buffers(self.window)
            glfw.poll_events()
            w, h = glfw.get_framebuffer_size(self.window)
            if w > 0 and h > 0:  # 0 x 0 while minimised
                self.ctx.screen.viewport = (0, 0, w, h)

    def set_title(self, title: str) -> None:
        """The window's title (nothing headless)."""
        if self.window is not None:
            import glfw

            glfw.set_window_title(self.window, title)

    def poll(self) -> None:
        """Handle pending window events without drawing (a still scene)."""
        if self.window is not None:
            import glfw

            glfw.poll_events()

    def close(self) -> None:
        """Release the context and destroy the window (glfw stays initialised for others)."""
        self.ctx.release()
        if self.window is not None:
            import glfw

            glfw.destroy_window(self.window)
            self.window = None


def create(mode: str = "auto", width: int = 640, height: int = 480, title: str = "liquidlab") -> Surface:
    """Make a GL 3.3 context.

    Parameters
    ----------
    mode : {"window", "headless", "auto"}
        "auto" opens a window when DISPLAY is set and glfw can open one, else goes headless.
    width, height : int
        The window's size in pixels (ignored headless: the scene renders to its own buffer).
    title : str
        The window title.

    Raises
    ------
    GLUnavailable
        When the requested kind of context cannot be made; the message says why.

    Notes
    -----
    Make one kind per process: libglvnd refuses a GLX window context (X error BadAccess, which
    ends the process) on a thread that already has a headless EGL context current.
    """
    if mode not in MODES:
        raise ValueError(f"render mode: expected one of {MODES}, got {mode!r}")
    if mode == "headless" or (mode == "auto" and not os.environ.get("DISPLAY")):
        return _headless()
    try:
        return _window(width, height, title)
    except GLUnavailable:
        if mode == "window":
            raise
        return _headless()


def _headless() -> Surface:
    try:
        # moderngl's stubs type every setting as a dict; backend is a name
        ctx = moderngl.create_standalone_context(require=GL_VERSION, backend="egl")  # type: ignore[arg-type]
    except Exception as exc:  # moderngl raises bare Exception when EGL is missing
        raise GLUnavailable(f"headless: no EGL context: {exc}") from None
    return Surface(ctx, "headless")


def _window(width: int, height: int, title: str) -> Surface:
    import glfw

    if not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
        raise GLUnavailable("window: no DISPLAY is set")
    # glfw reports its errors as warnings (or raises them, if so configured): turn either
    # into one GLUnavailable that says what glfw said.
    with warnings.catch_warnings(record=True) as said:
        warnings.simplefilter("always")
        try:
            window = _open(glfw, width, height, title)
        except glfw.GLFWError as exc:
            said.append(warnings.WarningMessage(str(exc), glfw.GLFWError, "", 0))
            window = None
    if not window:
        why = "; ".join(str(w.message) for w in said) or "no reason given"
        raise GLUnavailable(
            f"window: glfw cannot open a {width}x{height} GL 3.3 window on DISPLAY={os.environ.get('DISPLAY')!r}: {why}"
        )
    glfw.make_context_current(window)
    glfw.swap_interval(0)  # the node paces frames itself; vsync under Xvfb only adds jitter
    return Surface(moderngl.create_context(require=GL_VERSION), "window", window)


def _open(glfw, width: int, height: int, title: str):
    """A glfw window with a core-profile context, or None."""
    if not glfw.init():
        return None
    glfw.window_hint(glfw.CONTEXT_VERSION_MAJOR, GL_VERSION // 100)
    glfw.window_hint(glfw.CONTEXT_VERSION_MINOR, GL_VERSION // 10 % 10)
    glfw.window_hint(glfw.OPENGL_PROFILE, glfw.OPENGL_CORE_PROFILE)
    glfw.window_hint(glfw.OPENGL_FORWARD_COMPAT, True)
    return glfw.create_window(width, height, title, None, None)

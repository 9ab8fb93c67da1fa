"""The window's help: the controls written over the frame, shown for the first seconds and
toggled with `h` (DESIGN 6: how to move and pour is not left to a docstring)."""

from __future__ import annotations

import moderngl
import numpy as np

from . import programs

HELP_LINES = (
    "left drag: move the cup (a click on another picks it; the title names it)",
    "wheel: raise or lower it",
    "Shift + drag or Shift + wheel: tilt it (that pours)",
    "right or middle drag, arrows: orbit      Ctrl + wheel, + and -: zoom",
    "r: the cup back where it was      u: stand it upright      h: this help",
)
SHOWN_S = 8.0  # the help is on screen this long after the window opens, then on `h`
MARGIN_PX = 8
FONT_PX = 15  # the text's size: readable at arm's length on a 1280x720 window
BACKDROP = (16, 18, 24, 190)  # RGBA: dark and mostly opaque, so the text reads over glass


def help_picture(lines=HELP_LINES) -> np.ndarray:
    """The help as an RGBA picture (h, w, 4) uint8, row 0 at the top: white text on a dark
    translucent backdrop (Pillow's own bitmap font)."""
    from PIL import Image, ImageDraw, ImageFont

    font = ImageFont.load_default(size=FONT_PX)
    measure = ImageDraw.Draw(Image.new("RGBA", (1, 1)))
    boxes = [measure.textbbox((0, 0), line, font=font) for line in lines]
    line_h = int(max(b[3] - b[1] for b in boxes)) + 4
    width = int(max(b[2] for b in boxes)) + 2 * MARGIN_PX
    image = Image.new("RGBA", (width, line_h * len(lines) + 2 * MARGIN_PX), BACKDROP)
    draw = ImageDraw.Draw(image)
    for k, line in enumerate(lines):
        draw.text((MARGIN_PX, MARGIN_PX + k * line_h), line, font=font, fill=(255, 255, 255, 255))
    return np.asarray(image)


class HelpState:
    """Whether the help shows: for its first `SHOWN_S` from ``opened`` (s, monotonic), then
    after each odd press of `h`; a press in the first seconds hides it at once."""

    def __init__(self, opened: float) -> None:
        self.on, self.until, self.presses = True, opened + SHOWN_S, 0

    def shown(self, presses: int, now: float) -> bool:
        """``presses`` of `h` so far, ``now`` (s, monotonic)."""
        if presses != self.presses:
            self.on ^= (presses - self.presses) % 2 == 1
            self.presses, self.until = presses, 0.0
        elif self.until and now > self.until:
            self.on, self.until = False, 0.0
        return self.on


class HelpOverlay:
    """The help picture as a texture, drawn at the frame's top-left corner."""

    def __init__(self, ctx: moderngl.Context) -> None:
        self.ctx = ctx
        self.picture = help_picture()
        h, w = self.picture.shape[:2]
        self.texture = ctx.texture((w, h), 4, np.ascontiguousarray(self.picture).tobytes())
        self.texture.filter = moderngl.NEAREST, moderngl.NEAREST  # pixel for pixel: text stays sharp
        self.prog = programs.load(ctx, "overlay")
        x0, y0, x1, y1 = MARGIN_PX, MARGIN_PX, MARGIN_PX + w, MARGIN_PX + h
        quad = np.array(
            [[x0, y0, 0, 0], [x1, y0, 1, 0], [x0, y1, 0, 1], [x1, y0, 1, 0], [x1, y1, 1, 1], [x0, y1, 0, 1]], "f4"
        )
        self.buffer = ctx.buffer(quad.tobytes())
        self.vao = ctx.vertex_array(self.prog, [(self.buffer, "2f 2f", "in_px", "in_uv")])

    def draw(self, target: moderngl.Framebuffer) -> None:
        """Blend the help over what ``target`` holds (depth ignored)."""
        target.use()
        self.ctx.disable(moderngl.DEPTH_TEST)
        self.ctx.enable(moderngl.BLEND)
        self.ctx.blend_func = moderngl.SRC_ALPHA, moderngl.ONE_MINUS_SRC_ALPHA
        self.texture.use(0)
        self.prog["picture"].value = 0  # type: ignore[union-attr]
        self.prog["viewport"].value = tuple(float(v) for v in target.viewport[2:])  # type: ignore[union-attr]
        self.vao.render(moderngl.TRIANGLES)

    def release(self) -> None:
        for obj in (self.vao, self.buffer, self.texture, self.prog):
            obj.release()

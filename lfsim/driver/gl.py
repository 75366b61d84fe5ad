"""OpenGL backends: the same moderngl code drives real windows (glfw) or offscreen framebuffers (EGL).

Each panel has a :class:`PanelRenderer`: two texture arrays (the double buffer's slots) holding
the T sub-frames of drive levels as *integer* textures (``GL_RGB8UI`` / ``GL_RGB16UI``), and a
fragment shader that ``texelFetch``-es the level of its pixel in sub-frame ``t`` and writes
``level / max_level`` into the framebuffer. No filtering, no colour management and no
interpolation touch the levels, so an 8-bit framebuffer holds exactly the drive levels and a
16-bit normalised one holds them exactly after ``round(v · max / 65535)``.

Layouts: ``"span"`` — one surface ``2W × H`` with the front panel on the left and the rear on
the right (a single window spanning two monitors arranged side by side: one buffer swap per
frame keeps the panels in lock-step); ``"dual"`` — one surface (window / framebuffer) per panel.

Backends: :class:`HeadlessBackend` renders into framebuffer objects of a standalone EGL
context and can read back exactly what each panel shows; :class:`WindowBackend` opens glfw
windows (full screen on chosen monitors, or a spanning window) with vsync.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._extras import require
from .drive import DriveSet

__all__ = ["PanelRenderer", "GLBackend", "HeadlessBackend", "WindowBackend", "egl_available", "LAYOUTS"]

LAYOUTS = ("span", "dual")
PANELS = ("front", "rear")

_VERTEX = """
#version 330
void main() {
    vec2 p = vec2(float((gl_VertexID << 1) & 2), float(gl_VertexID & 2));   // full-screen triangle
    gl_Position = vec4(p * 2.0 - 1.0, 0.0, 1.0);
}
"""

_FRAGMENT = """
#version 330
uniform highp usampler2DArray levels;
uniform int layer;          // sub-frame t
uniform ivec2 origin;       // lower-left corner of this panel's viewport, window pixels
uniform ivec2 panel;        // panel size (W, H)
uniform ivec2 offset;       // top-left pixel (col, row) of the mask set within the panel
uniform ivec2 flip;         // mirror the panel image (mounting orientation)
uniform float max_level;    // 2^bits - 1
uniform uint fill;          // level outside the mask set
out vec4 color;
void main() {
    ivec2 p = ivec2(gl_FragCoord.xy) - origin;           // GL: x right, y up from the bottom
    int col = p.x;
    int row = panel.y - 1 - p.y;                          // lfsim: row 0 at the top
    if (flip.x != 0) col = panel.x - 1 - col;
    if (flip.y != 0) row = panel.y - 1 - row;
    ivec2 q = ivec2(col, row) - offset;
    ivec3 sz = textureSize(levels, 0);
    uvec3 v = uvec3(fill);
    if (q.x >= 0 && q.y >= 0 && q.x < sz.x && q.y < sz.y)
        v = texelFetch(levels, ivec3(q, layer), 0).rgb;
    color = vec4(vec3(v) / max_level, 1.0);
}
"""


def egl_available() -> tuple[bool, str]:
    """Whether a headless EGL OpenGL 3.3+ context can be created here (and why not)."""
    try:
        require("moderngl", "driver", "the GL display driver")
        import moderngl
        ctx = moderngl.create_standalone_context(backend="egl")
    except Exception as exc:          # noqa: BLE001 - any failure means "not available"
        return False, f"{type(exc).__name__}: {exc}"
    ok = ctx.version_code >= 330
    info = ctx.info.get("GL_RENDERER", "?")
    ctx.release()
    return ok, info


class PanelRenderer:
    """Shows one panel: two texture-array slots of drive levels and the drawing shader.

    Parameters
    ----------
    ctx : moderngl.Context
        The context of the surface this panel is drawn into.
    panel_size : (W, H) int
        Panel resolution.
    bit_depth : int
        Bits per channel of the drive levels.
    flip : (bool, bool)
        Mirror horizontally / vertically (panel mounting).
    """

    def __init__(self, ctx, panel_size, bit_depth: int, *, flip=(False, False)):
        import moderngl
        self.ctx = ctx
        self.panel_size = (int(panel_size[0]), int(panel_size[1]))
        self.bit_depth = int(bit_depth)
        self.prog = ctx.program(vertex_shader=_VERTEX, fragment_shader=_FRAGMENT)
        self.vao = ctx.vertex_array(self.prog, [])
        self.slots: list = [None, None]           # texture arrays
        self.slot_sets: list = [None, None]       # DriveSet held by each slot
        self.flip = (bool(flip[0]), bool(flip[1]))
        self._nearest = (moderngl.NEAREST, moderngl.NEAREST)
        self._moderngl = moderngl

    def upload(self, slot: int, dset: DriveSet, panel: str) -> None:
        """Copy the T sub-frames of ``panel`` of ``dset`` into texture slot ``slot``."""
        levels = getattr(dset, panel)                       # (T, h, w, 3)
        T, h, w, _ = levels.shape
        dtype = "u1" if levels.dtype == np.uint8 else "u2"
        tex = self.slots[slot]
        if tex is None or tex.size != (w, h, T) or tex.dtype != dtype:
            if tex is not None:
                tex.release()
            tex = self.ctx.texture_array((w, h, T), 3, dtype=dtype, alignment=1)
            tex.filter = self._nearest
            self.slots[slot] = tex
        tex.write(np.ascontiguousarray(levels).tobytes(), alignment=1)
        self.slot_sets[slot] = dset

    def draw(self, slot: int, t: int, viewport) -> None:
        """Draw sub-frame ``t`` of slot ``slot`` into ``viewport = (x, y, W, H)`` of the bound framebuffer."""
        dset = self.slot_sets[slot]
        if dset is None:
            raise RuntimeError("PanelRenderer.draw: slot holds no mask set")
        self.ctx.viewport = viewport
        self.slots[slot].use(0)
        p = self.prog
        p["levels"] = 0
        p["layer"] = int(t)
        p["origin"] = (int(viewport[0]), int(viewport[1]))
        p["panel"] = self.panel_size
        p["offset"] = dset.offset
        p["flip"] = (int(self.flip[0]), int(self.flip[1]))
        p["max_level"] = float(dset.max_level)
        p["fill"] = int(dset.fill)
        self.vao.render(self._moderngl.TRIANGLES, vertices=3)

    def release(self) -> None:
        for tex in self.slots:
            if tex is not None:
                tex.release()
        self.vao.release()
        self.prog.release()


@dataclass
class _Surface:
    """A drawable: a context, a framebuffer (or window) and the panels drawn into it."""

    ctx: object
    fbo: object
    panels: list          # [(panel name, renderer, viewport)]
    window: object = None


class GLBackend:
    """Common code of the GL backends: upload into slots, draw sub-frame t of a slot, present.

    Subclasses create :attr:`surfaces` and implement :meth:`_swap`.
    """

    vsync = False
    name = "gl"

    def __init__(self, panel_size, bit_depth: int = 8, layout: str = "span"):
        if layout not in LAYOUTS:
            raise ValueError(f"layout must be one of {LAYOUTS}, got {layout!r}")
        self.panel_size = (int(panel_size[0]), int(panel_size[1]))
        self.bit_depth = int(bit_depth)
        self.layout = layout
        self.surfaces: list[_Surface] = []

    def _viewports(self):
        W, H = self.panel_size
        if self.layout == "span":
            return [[("front", (0, 0, W, H)), ("rear", (W, 0, W, H))]]
        return [[("front", (0, 0, W, H))], [("rear", (0, 0, W, H))]]

    def upload(self, slot: int, dset: DriveSet) -> None:
        """Put ``dset`` into slot ``slot`` of every panel (the slot must not be on screen)."""
        dset.check_fits(self.panel_size, self.bit_depth)
        for s in self.surfaces:
            self._make_current(s)
            for name, renderer, _ in s.panels:
                renderer.upload(slot, dset, name)

    def present(self, slot: int, t: int) -> None:
        """Draw sub-frame ``t`` of slot ``slot`` on both panels and show it."""
        for s in self.surfaces:
            self._make_current(s)
            s.fbo.use()
            for _, renderer, vp in s.panels:
                renderer.draw(slot, t, vp)
        self._swap()

    def _make_current(self, s: _Surface) -> None:
        pass

    def _swap(self) -> None:
        raise NotImplementedError

    def close(self) -> None:
        for s in self.surfaces:
            self._make_current(s)
            for _, r, _ in s.panels:
                r.release()
        self.surfaces = []

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def describe(self) -> dict:
        return {"backend": self.name, "layout": self.layout, "panel_size": list(self.panel_size),
                "bit_depth": self.bit_depth}


class HeadlessBackend(GLBackend):
    """Offscreen framebuffers in a standalone EGL context (no display needed).

    The framebuffer format holds the levels exactly: RGBA8 for up to 8 bits, RGBA16 (unsigned
    normalised) above. :meth:`read_panels` returns what each panel currently shows.
    """

    name = "headless"

    def __init__(self, panel_size, bit_depth: int = 8, layout: str = "span", *, flip=None):
        super().__init__(panel_size, bit_depth, layout)
        require("moderngl", "driver", "the headless GL display driver (lfsim drive --headless)")
        import moderngl
        try:
            self.ctx = moderngl.create_standalone_context(backend="egl")
        except Exception as exc:   # noqa: BLE001
            raise RuntimeError(f"headless driver: cannot create an EGL OpenGL context ({exc})") from None
        self._fb_dtype = "f1" if bit_depth <= 8 else "nu2"
        flip = flip or {}
        W, H = self.panel_size
        for group in self._viewports():
            width = max(vp[0] + vp[2] for _, vp in group)
            rb = self.ctx.renderbuffer((width, H), 4, dtype=self._fb_dtype)
            fbo = self.ctx.framebuffer(color_attachments=[rb])
            panels = [(name, PanelRenderer(self.ctx, self.panel_size, bit_depth, flip=flip.get(name, (False, False))), vp)
                      for name, vp in group]
            self.surfaces.append(_Surface(self.ctx, fbo, panels))
        self.presented = 0

    def _swap(self) -> None:
        self.ctx.finish()                 # the frame is complete in the framebuffer
        self.presented += 1

    def read_raw(self, panel: str) -> np.ndarray:
        """Framebuffer contents of ``panel`` in GL order (row 0 = bottom), ``(H, W, 3)`` uint8/uint16."""
        for s in self.surfaces:
            for name, _, (x, y, w, h) in s.panels:
                if name == panel:
                    dt = np.uint8 if self._fb_dtype == "f1" else np.uint16
                    raw = s.fbo.read(viewport=(x, y, w, h), components=3, alignment=1, dtype=self._fb_dtype)
                    return np.frombuffer(raw, dtype=dt).reshape(h, w, 3)
        raise ValueError(f"no panel named {panel!r}; panels are {PANELS}")

    def read_panel(self, panel: str) -> np.ndarray:
        """Drive levels ``panel`` shows now, ``(H, W, 3)``, row 0 at the top."""
        raw = self.read_raw(panel)[::-1]
        top = 2 ** self.bit_depth - 1
        if self._fb_dtype == "f1" and top == 255:
            return np.ascontiguousarray(raw)
        full = 255 if self._fb_dtype == "f1" else 65535
        dt = np.uint8 if self.bit_depth <= 8 else np.uint16
        return np.rint(raw.astype(np.float64) * (top / full)).astype(dt)

    def read_panels(self) -> tuple[np.ndarray, np.ndarray]:
        """(front, rear) drive levels now on the panels, each ``(H, W, 3)``."""
        return self.read_panel("front"), self.read_panel("rear")

    def close(self) -> None:
        super().close()
        self.ctx.release()


class WindowBackend(GLBackend):
    """Real windows through glfw.

    Parameters
    ----------
    panel_size : (W, H)
        Panel resolution.
    layout : {"span", "dual"}
        ``"span"``: one borderless window of ``2W × H`` at ``position`` (the OS arranges the
        two panels as one desktop side by side, front left); ``"dual"``: one full-screen window
        per panel on monitors ``monitors = (front, rear)``.
    monitors : (int, int)
        glfw monitor indices for the dual layout.
    position : (x, y)
        Desktop position of the spanning window (the left edge of the front panel).
    vsync : bool
        Wait for the vertical blank on each swap (the rear window in the dual layout swaps
        without waiting, right after the front one).
    """

    name = "window"

    def __init__(self, panel_size, bit_depth: int = 8, layout: str = "span", *, monitors=(0, 1), position=(0, 0),
                 vsync: bool = True, flip=None, title: str = "lfsim drive"):
        super().__init__(panel_size, bit_depth, layout)
        require("glfw", "driver", "the window display driver (lfsim drive)")
        require("moderngl", "driver", "the window display driver (lfsim drive)")
        import glfw
        import moderngl
        self._glfw = glfw
        if not glfw.init():
            raise RuntimeError("window driver: glfw could not initialise (no display? use --headless)")
        self.vsync = bool(vsync)
        flip = flip or {}
        W, H = self.panel_size
        mons = glfw.get_monitors() or []
        glfw.window_hint(glfw.CONTEXT_VERSION_MAJOR, 3)
        glfw.window_hint(glfw.CONTEXT_VERSION_MINOR, 3)
        glfw.window_hint(glfw.OPENGL_PROFILE, glfw.OPENGL_CORE_PROFILE)
        glfw.window_hint(glfw.OPENGL_FORWARD_COMPAT, True)
        bits = 8 if bit_depth <= 8 else 10
        for hint in (glfw.RED_BITS, glfw.GREEN_BITS, glfw.BLUE_BITS):
            glfw.window_hint(hint, bits)
        try:
            for k, group in enumerate(self._viewports()):
                if layout == "span":
                    glfw.window_hint(glfw.DECORATED, False)
                    win = glfw.create_window(2 * W, H, title, None, None)
                    if win:
                        glfw.set_window_pos(win, int(position[0]), int(position[1]))
                else:
                    idx = monitors[k]
                    if idx >= len(mons):
                        raise RuntimeError(f"window driver: monitor {idx} requested for the {group[0][0]} panel but "
                                           f"only {len(mons)} monitor(s) are connected")
                    win = glfw.create_window(W, H, f"{title} ({group[0][0]})", mons[idx], None)
                if not win:
                    raise RuntimeError("window driver: glfw could not open a window with an OpenGL 3.3 context")
                glfw.make_context_current(win)
                glfw.swap_interval(1 if (self.vsync and k == 0) else 0)
                ctx = moderngl.create_context()
                panels = [(name, PanelRenderer(ctx, self.panel_size, bit_depth, flip=flip.get(name, (False, False))), vp)
                          for name, vp in group]
                self.surfaces.append(_Surface(ctx, ctx.screen, panels, window=win))
        except Exception:
            self.close()
            raise

    def _make_current(self, s: _Surface) -> None:
        self._glfw.make_context_current(s.window)

    def _swap(self) -> None:
        for s in self.surfaces:
            self._glfw.swap_buffers(s.window)
        self._glfw.poll_events()

    @property
    def should_close(self) -> bool:
        return any(self._glfw.window_should_close(s.window) for s in self.surfaces)

    def close(self) -> None:
        windows = [s.window for s in self.surfaces]
        super().close()
        for w in windows:
            self._glfw.destroy_window(w)
        self._glfw.terminate()

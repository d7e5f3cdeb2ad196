"""The viewport: a thin QOpenGLWidget that owns the GL context the renderer runs on.

It shows the last display image (false colour with legend, or shaded) as a textured triangle,
and turns mouse and keys into camera moves and probe clicks. It holds no physics: the camera
is an orbit (target, distance, azimuth, elevation) that it reports as (position, target, up).
"""
from __future__ import annotations

import math
from pathlib import Path

import moderngl
import numpy as np
from PySide6.QtCore import QPoint, Qt, Signal
from PySide6.QtGui import QSurfaceFormat
from PySide6.QtOpenGLWidgets import QOpenGLWidget
from PySide6.QtWidgets import QLabel

from render.gpu.context import wrap_current_context

SHADER = Path(__file__).with_name("shaders") / "present.glsl"


def release_current_egl() -> None:
    """Unbind any EGL context current in this thread (a headless one made earlier in the process).

    With libglvnd a thread holding a current EGL context cannot make Qt's GLX context current
    ("QOpenGLWidget: Failed to make context current"). The EGL context stays valid; whoever uses
    it again makes it current (``with ctx:`` in moderngl).
    """
    import ctypes

    try:
        egl = ctypes.CDLL("libEGL.so.1")
    except OSError:
        return
    egl.eglGetCurrentContext.restype = ctypes.c_void_p
    if not egl.eglGetCurrentContext():
        return
    egl.eglGetCurrentDisplay.restype = ctypes.c_void_p
    egl.eglMakeCurrent.argtypes = [ctypes.c_void_p] * 4
    egl.eglMakeCurrent(egl.eglGetCurrentDisplay(), None, None, None)


def set_default_gl_format() -> None:
    """OpenGL 4.3 core (compute shaders): call before the QApplication is created."""
    fmt = QSurfaceFormat()
    fmt.setVersion(4, 3)
    fmt.setProfile(QSurfaceFormat.OpenGLContextProfile.CoreProfile)
    fmt.setDepthBufferSize(24)
    QSurfaceFormat.setDefaultFormat(fmt)


class OrbitCamera:
    """Orbit around a target: distance [m], azimuth [°] clockwise from north, elevation [°]."""

    def __init__(self, position, target, fov_deg: float = 50.0):
        self.set_view(position, target, fov_deg)

    def set_view(self, position, target, fov_deg: float) -> None:
        position = np.asarray(position, dtype=float)
        self.target = np.asarray(target, dtype=float).copy()
        offset = position - self.target
        self.distance = max(float(np.linalg.norm(offset)), 1e-3)
        self.elevation = math.degrees(math.asin(max(-1.0, min(1.0, offset[2] / self.distance))))
        self.azimuth = math.degrees(math.atan2(offset[0], offset[1]))
        self.fov_deg = float(fov_deg)

    @property
    def position(self) -> np.ndarray:
        el, az = math.radians(self.elevation), math.radians(self.azimuth)
        return self.target + self.distance * np.array([math.cos(el) * math.sin(az), math.cos(el) * math.cos(az),
                                                       math.sin(el)])

    def orbit(self, d_azimuth: float, d_elevation: float) -> None:
        self.azimuth = (self.azimuth + d_azimuth) % 360.0
        self.elevation = max(-89.0, min(89.0, self.elevation + d_elevation))

    def zoom(self, factor: float) -> None:
        self.distance = max(1e-2, self.distance * factor)

    def pan(self, dx: float, dy: float) -> None:
        """Move the target by fractions of the view height, right (dx) and up (dy)."""
        forward = self.target - self.position
        forward /= np.linalg.norm(forward)
        right = np.cross(forward, [0.0, 0.0, 1.0])
        right /= max(np.linalg.norm(right), 1e-9)
        up = np.cross(right, forward)
        scale = 2.0 * self.distance * math.tan(math.radians(self.fov_deg) / 2.0)
        self.target = self.target + scale * (dx * right + dy * up)


class Viewport(QOpenGLWidget):
    """Shows the last image; emits camera changes and probe clicks (image pixel x, y)."""

    context_ready = Signal()
    camera_changed = Signal()              # while moving (coarse)
    camera_settled = Signal()              # after a move (refine)
    probe_clicked = Signal(int, int)       # pixel (column, row) in the render image, row 0 at the top
    probe_missed = Signal()                # a click outside the render image (the legend, the margins)
    home_requested = Signal()
    fit_requested = Signal()
    files_dropped = Signal(list)

    def __init__(self, parent=None):
        super().__init__(parent)
        self.ctx: moderngl.Context | None = None
        self.camera: OrbitCamera | None = None
        self.image: np.ndarray | None = None      # (H, W, 3) uint8 display image
        self.render_width = 0                     # width of the illuminance part of the image (no legend)
        self.busy = False
        self._texture = None
        self._program = None
        self._vao = None
        self._press: QPoint | None = None
        self._moved = False
        self.setFocusPolicy(Qt.FocusPolicy.StrongFocus)
        self.setAcceptDrops(True)
        self.setMinimumSize(160, 120)
        # Over the image while it no longer shows the settings (the last render failed).
        self.stale_banner = QLabel(self)
        self.stale_banner.setWordWrap(True)
        self.stale_banner.setStyleSheet("background: rgba(127, 29, 29, 220); color: white; padding: 6px;")
        self.stale_banner.hide()
        release_current_egl()

    def set_stale(self, reason: str | None) -> None:
        """Say over the image that it shows earlier settings (``reason``: why), or (None) that it is current."""
        if reason is None:
            self.stale_banner.hide()
            return
        self.stale_banner.setText(f"Not up to date: {reason}. The image shows the last settings that rendered.")
        self._place_banner()
        self.stale_banner.show()
        self.stale_banner.raise_()

    def _place_banner(self) -> None:
        self.stale_banner.setFixedWidth(max(80, self.width()))
        self.stale_banner.adjustSize()
        self.stale_banner.move(0, 0)

    def resizeEvent(self, event) -> None:
        super().resizeEvent(event)
        if self.stale_banner.isVisible():
            self._place_banner()

    def make_current(self) -> None:
        """Make the widget's context current (for rendering outside ``paintGL``)."""
        release_current_egl()
        self.makeCurrent()

    # ------------------------------------------------------------ GL
    def initializeGL(self) -> None:
        self.ctx = wrap_current_context()
        source = SHADER.read_text()
        head = "#version 430 core\n#define {}\n#line 1\n"
        self._program = self.ctx.program(vertex_shader=head.format("VERTEX_SHADER") + source,
                                         fragment_shader=head.format("FRAGMENT_SHADER") + source)
        self._vao = self.ctx.vertex_array(self._program, [])
        self.context_ready.emit()

    def set_image(self, image: np.ndarray, render_width: int) -> None:
        """Show a display image (H, W, 3) uint8; its first ``render_width`` columns are the render."""
        self.image = np.ascontiguousarray(image, dtype=np.uint8)
        self.render_width = int(render_width)
        if self.ctx is not None:
            self.make_current()
            if self._texture is not None:
                self._texture.release()
            h, w = self.image.shape[:2]
            self._texture = self.ctx.texture((w, h), 3, self.image.tobytes(), alignment=1)
            self._texture.filter = (moderngl.LINEAR, moderngl.LINEAR)
            # Clamped: with the default repeat, the edge rows would blend with the opposite edge.
            self._texture.repeat_x = self._texture.repeat_y = False
            self.doneCurrent()
        self.update()

    def image_rect(self) -> tuple[float, float, float, float]:
        """(x0, y0, w, h) of the image in widget pixels, y down, letterboxed."""
        if self.image is None:
            return 0.0, 0.0, float(self.width()), float(self.height())
        ih, iw = self.image.shape[:2]
        scale = min(self.width() / iw, self.height() / ih)
        w, h = iw * scale, ih * scale
        return (self.width() - w) / 2.0, (self.height() - h) / 2.0, w, h

    def paintGL(self) -> None:
        if self.ctx is None:
            return
        fbo = self.ctx.detect_framebuffer(self.defaultFramebufferObject())
        fbo.use()
        ratio = self.devicePixelRatioF()
        fbo.viewport = (0, 0, int(self.width() * ratio), int(self.height() * ratio))
        self.ctx.disable(moderngl.DEPTH_TEST | moderngl.BLEND | moderngl.CULL_FACE)
        fbo.clear(0.18, 0.18, 0.2, 1.0)
        if self._texture is None:
            return
        x0, y0, w, h = self.image_rect()
        W, H = max(self.width(), 1), max(self.height(), 1)
        self._texture.use(location=0)
        self._program["image"].value = 0
        self._program["rect"].value = (x0 / W, 1.0 - (y0 + h) / H, w / W, h / H)
        self._program["background"].value = (0.18, 0.18, 0.2)
        self._vao.render(moderngl.TRIANGLES, vertices=3)

    def release_gl(self) -> None:
        if self.ctx is None:
            return
        self.make_current()
        for obj in (self._texture, self._vao, self._program):
            if obj is not None:
                obj.release()
        self._texture = self._vao = self._program = None
        self.doneCurrent()

    # ------------------------------------------------------------ mapping
    def widget_to_pixel(self, x: float, y: float) -> tuple[int, int] | None:
        """Render-image pixel (column, row) under widget point (x, y), or None outside the render."""
        if self.image is None:
            return None
        x0, y0, w, h = self.image_rect()
        ih, iw = self.image.shape[:2]
        col = int((x - x0) / w * iw)
        row = int((y - y0) / h * ih)
        if 0 <= col < self.render_width and 0 <= row < ih:
            return col, row
        return None

    def pixel_to_widget(self, col: int, row: int) -> QPoint:
        x0, y0, w, h = self.image_rect()
        ih, iw = self.image.shape[:2]
        return QPoint(int(x0 + (col + 0.5) * w / iw), int(y0 + (row + 0.5) * h / ih))

    # ------------------------------------------------------------ interaction
    def mousePressEvent(self, event) -> None:
        self._press = event.position().toPoint()
        self._last = self._press
        self._moved = False

    def mouseMoveEvent(self, event) -> None:
        if self._press is None or self.camera is None:
            return
        p = event.position().toPoint()
        d = p - self._last
        self._last = p
        if (p - self._press).manhattanLength() > 3:
            self._moved = True
        if not self._moved:
            return
        buttons = event.buttons()
        if buttons & Qt.MouseButton.LeftButton and not event.modifiers() & Qt.KeyboardModifier.ShiftModifier:
            self.camera.orbit(-0.4 * d.x(), 0.4 * d.y())
        elif buttons & Qt.MouseButton.RightButton:
            self.camera.zoom(1.01 ** d.y())
        else:
            self.camera.pan(-d.x() / max(self.height(), 1), d.y() / max(self.height(), 1))
        self.camera_changed.emit()

    def mouseReleaseEvent(self, event) -> None:
        if self._press is None:
            return
        if self._moved:
            self.camera_settled.emit()
        elif event.button() == Qt.MouseButton.LeftButton:
            pixel = self.widget_to_pixel(event.position().x(), event.position().y())
            if pixel is not None:
                self.probe_clicked.emit(*pixel)
            else:
                self.probe_missed.emit()
        self._press = None

    def wheelEvent(self, event) -> None:
        if self.camera is None:
            return
        self.camera.zoom(0.9 if event.angleDelta().y() > 0 else 1.0 / 0.9)
        self.camera_changed.emit()
        self.camera_settled.emit()

    def keyPressEvent(self, event) -> None:
        key = event.key()
        if key == Qt.Key.Key_Home:
            self.home_requested.emit()
            return
        if key == Qt.Key.Key_F:
            self.fit_requested.emit()
            return
        if self.camera is None:
            return super().keyPressEvent(event)
        moves = {Qt.Key.Key_Left: (-5, 0), Qt.Key.Key_Right: (5, 0), Qt.Key.Key_Up: (0, 5), Qt.Key.Key_Down: (0, -5)}
        if key in moves:
            if event.modifiers() & Qt.KeyboardModifier.ShiftModifier:
                self.camera.pan(moves[key][0] / 50.0, moves[key][1] / 50.0)
            else:
                self.camera.orbit(*moves[key])
        elif key in (Qt.Key.Key_Plus, Qt.Key.Key_Equal):
            self.camera.zoom(0.9)
        elif key == Qt.Key.Key_Minus:
            self.camera.zoom(1.0 / 0.9)
        else:
            return super().keyPressEvent(event)
        self.camera_changed.emit()
        self.camera_settled.emit()

    def dragEnterEvent(self, event) -> None:
        if event.mimeData().hasUrls():
            event.acceptProposedAction()

    def dropEvent(self, event) -> None:
        paths = [u.toLocalFile() for u in event.mimeData().urls() if u.isLocalFile()]
        if paths:
            self.files_dropped.emit(paths)

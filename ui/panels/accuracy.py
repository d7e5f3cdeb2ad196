"""Accuracy panel: discretisation Δθ/Δφ, accumulation mode, slices, bits, shadow resolution, the
levels of edge refinement, and the method of probe clicks and grids (per-element or per-receiver
maps, or the planner's choice; docs/design.md §9).

Shows the planner's pass count and error bound before a render and the measured time after;
warns that ``naive8`` loses light in its 8-bit target (the planner's figures once planned), and says
which slice counts S split the bits B.
"""
from __future__ import annotations

from PySide6.QtCore import Qt
from PySide6.QtWidgets import QComboBox, QDoubleSpinBox, QFormLayout, QLabel, QSizePolicy, QSpinBox, QWidget

from render.gpu.accumulation import BITS_RANGE, MODES, SLICES_RANGE, validate_bits
from render.gpu.refinement import MAX_REFINE_LEVELS
from sky_models.discretisation import DELTA_RANGE_DEG, element_steps
from sky_models.errors import InputError


def _splits(total_bits: int, slices: int) -> bool:
    """Whether B bits split into S slices the renderer accepts (``validate_bits``)."""
    try:
        validate_bits(total_bits, slices)
    except InputError:
        return False
    return True


def _next_allowed(allowed, value: float, steps: int) -> float:
    """The ``steps``-th allowed value above (steps > 0) or below ``value``, or the end one."""
    allowed = sorted(allowed)
    if not allowed:
        return value
    if steps > 0:
        above = [v for v in allowed if v > value + 1e-9]
        return above[min(steps, len(above)) - 1] if above else allowed[-1]
    below = [v for v in allowed if v < value - 1e-9]
    return below[max(steps, -len(below))] if below else allowed[0]


class _StepAmongAllowed:
    """A spin box whose arrows and Page keys move between the values ``allowed()`` returns (a typed
    value stands; the plan says why it cannot be used)."""

    def allowed(self):   # overridden per box
        return ()

    def stepBy(self, steps: int) -> None:  # noqa: N802 - Qt's name
        self.setValue(_next_allowed(self.allowed(), self.value(), steps))


class StepSpinBox(_StepAmongAllowed, QDoubleSpinBox):
    """Δθ or Δφ: the arrows give only steps that divide 90° or 360° (``element_steps``)."""

    def __init__(self, total_deg: float):
        super().__init__()
        self.total_deg = total_deg

    def allowed(self):
        return element_steps(self.total_deg, self.minimum(), self.maximum(), self.decimals())


class SliceSpinBox(_StepAmongAllowed, QSpinBox):
    """Slices S: the arrows give only the S that split the current bits B (``validate_bits``)."""

    def __init__(self, total_bits):
        super().__init__()
        self.total_bits = total_bits     # a callable: the B the panel shows

    def allowed(self):
        return [s for s in range(self.minimum(), self.maximum() + 1) if _splits(self.total_bits(), s)]


MODE_TIPS = {
    "float": "float32 sum: the modern reference",
    "naive8": "every element blended into 8 bits: the paper's problem (small contributions round to 0: loses light)",
    "accum": "each element drawn into 8 bits, then accumulated in high precision: the paper's baseline",
    "bits": "the paper's bit decomposition: S slices of B bits, exact up to the reported rounding bound",
}


class AccuracyPanel(QWidget):
    def __init__(self, settings, changed, parent=None):
        super().__init__(parent)
        self.settings = settings
        self.changed = changed
        form = QFormLayout(self)
        self.dtheta = self._angle(90.0, "Zenith-angle step of the sky elements [°]; the arrows give the steps "
                                        "that divide 90°")
        self.dphi = self._angle(360.0, "Azimuth step of the sky elements [°]; the arrows give the steps that "
                                       "divide 360°")
        form.addRow("Δθ [°]", self.dtheta)
        form.addRow("Δφ [°]", self.dphi)
        self.mode = QComboBox()
        for m in MODES:
            self.mode.addItem(m, m)
            self.mode.setItemData(self.mode.count() - 1, MODE_TIPS[m], 3)  # Qt.ToolTipRole
        self.mode.setToolTip("Accumulation mode of the per-element maps (docs/design.md §3): the image, and probes "
                             "and grids when they use per-element maps")
        form.addRow("Mode", self.mode)
        self.slices = SliceSpinBox(lambda: self.bits.value()); self.slices.setRange(*SLICES_RANGE)
        self.slices.setToolTip("Bit-decomposition slices S (bits mode, per-element maps); the arrows give the S "
                               "that split B")
        self.bits = QSpinBox(); self.bits.setRange(*BITS_RANGE)
        self.bits.setToolTip("Fixed-point bits B (bits mode, per-element maps)")
        self.shadow = QComboBox()
        for r in (128, 256, 512, 1024, 2048):
            self.shadow.addItem(f"{r}²", r)
        self.shadow.setToolTip("Shadow-map resolution per sky element [texels]")
        form.addRow("Slices S", self.slices)
        form.addRow("Bits B", self.bits)
        self.slice_hint = QLabel(); self.slice_hint.setWordWrap(True)   # which S split this B
        self.slice_hint.setStyleSheet("color: palette(mid)")
        form.addRow(self.slice_hint)
        form.addRow("Shadow maps", self.shadow)
        self.refine = QSpinBox(); self.refine.setRange(0, MAX_REFINE_LEVELS)
        self.refine.setSpecialValueText("off")
        self.refine.setToolTip("Edge refinement of probe clicks and grids: each sky element a sensor sees partly "
                               "(e.g. at a window's edge) is replaced by its four Δ/2 children, those still on an "
                               "edge by theirs (Δ/4), … — levels; more is more accurate and slower")
        form.addRow("Edge refinement", self.refine)
        self.points = QComboBox()
        for label, value in (("auto (the planner's cheaper)", "auto"), ("per-element maps", "elements"),
                             ("per-receiver maps", "receivers")):
            self.points.addItem(label, value)
        self.points.setToolTip("How probe clicks and grids are computed: a shadow map per sky element (the paper's "
                               "method; mode, slices and refinement apply), a hemicube drawn from each point (the sky "
                               "integrated texel by texel), or the one the planner predicts cheaper. The image always "
                               "uses per-element maps")
        form.addRow("Points", self.points)
        self.warning = QLabel(); self.warning.setWordWrap(True); self.warning.setStyleSheet("color: #b45309")
        self.plan_label = QLabel(); self.plan_label.setWordWrap(True)
        self.plan_label.setTextInteractionFlags(Qt.TextInteractionFlag.TextSelectableByMouse)
        self.plan_label.setSizePolicy(QSizePolicy.Policy.Ignored, QSizePolicy.Policy.Preferred)  # wraps to the dock
        self.time_label = QLabel()
        form.setRowWrapPolicy(QFormLayout.RowWrapPolicy.WrapLongRows)
        form.addRow(self.warning)
        form.addRow(QLabel("Plan"))
        form.addRow(self.plan_label)                       # the full width: the text wraps, never cut
        form.addRow("Last render", self.time_label)
        self.sync()
        for w in (self.dtheta, self.dphi):
            w.valueChanged.connect(self._edited)
        for w in (self.slices, self.bits):
            w.valueChanged.connect(self._edited)
        self.mode.currentIndexChanged.connect(self._edited)
        self.shadow.currentIndexChanged.connect(self._edited)
        self.refine.valueChanged.connect(self._edited)
        self.points.currentIndexChanged.connect(self._edited)

    @staticmethod
    def _angle(total_deg: float, tip: str) -> QDoubleSpinBox:
        box = StepSpinBox(total_deg)
        box.setRange(*DELTA_RANGE_DEG)
        box.setDecimals(2)
        box.setSingleStep(1.0)
        box.setSuffix(" °")
        box.setKeyboardTracking(False)
        box.setToolTip(tip)
        return box

    def _widgets(self):
        return (self.dtheta, self.dphi, self.mode, self.slices, self.bits, self.shadow, self.refine, self.points)

    def sync(self) -> None:
        a = self.settings.accuracy
        for w in self._widgets():
            w.blockSignals(True)
        self.dtheta.setValue(a.dtheta_deg)
        self.dphi.setValue(a.dphi_deg)
        self.mode.setCurrentIndex(self.mode.findData(a.mode))
        self.slices.setValue(a.slices)
        self.bits.setValue(a.bits)
        index = self.shadow.findData(a.shadow_resolution)
        if index < 0:
            self.shadow.addItem(f"{a.shadow_resolution}²", a.shadow_resolution)
            index = self.shadow.count() - 1
        self.shadow.setCurrentIndex(index)
        self.refine.setValue(int(a.refine_levels))
        self.points.setCurrentIndex(max(0, self.points.findData(a.point_method)))
        for w in self._widgets():
            w.blockSignals(False)
        self._update()

    def _update(self) -> None:
        a = self.settings.accuracy
        bits_mode = a.mode == "bits"
        self.slices.setEnabled(bits_mode)
        self.bits.setEnabled(bits_mode)
        splits = [str(s) for s in range(self.slices.minimum(), self.slices.maximum() + 1) if _splits(a.bits, s)]
        self.slice_hint.setText((f"B = {a.bits} splits into S = {', '.join(splits)} (slices of ≤ 8 bits)" if splits
                                 else f"no S splits B = {a.bits} into equal slices of ≤ 8 bits") if bits_mode else "")
        if a.mode == "naive8" and min(a.dtheta_deg, a.dphi_deg) <= 5.0:
            self.warning.setText("naive8 at Δ ≤ 5°: each element's contribution is rounded to a whole 8-bit unit "
                                 "of Σ|V_k|/255, so small contributions round to 0 and this mode loses light "
                                 "(all of it at fine Δ). Use bits or float.")
        else:
            self.warning.setText("")

    def _edited(self, *_args) -> None:
        a = self.settings.accuracy
        a.dtheta_deg = float(self.dtheta.value())
        a.dphi_deg = float(self.dphi.value())
        a.mode = self.mode.currentData()
        a.slices = int(self.slices.value())
        a.bits = int(self.bits.value())
        a.shadow_resolution = int(self.shadow.currentData())
        a.refine_levels = int(self.refine.value())
        a.point_method = self.points.currentData()
        self._update()
        self.changed(False)

    def show_plan(self, plan, passes: int | None = None, warn: bool = True) -> None:
        """The planner's summary before rendering: mode summary, pass count, accumulation error bound
        (the rounding of the accumulation only; the sky discretisation error is not in it), and
        (``warn``) the mode's warning."""
        parts = []
        summary = getattr(plan, "mode_summary", None)
        if summary:
            parts.append(str(summary))
        if passes is not None:
            parts.append(f"{passes} pass" + ("" if passes == 1 else "es"))
        bound = getattr(plan, "error_bound_lux", None)
        if bound is not None:  # the summary states the bound; say what it leaves out
            parts.append("the bound excludes the sky discretisation error (compare with a finer Δ)")
        self.plan_label.setText("; ".join(parts))
        if warn and getattr(plan, "warning", ""):   # the planner's own figures replace the Δ rule of thumb
            self.warning.setText(plan.warning)

    def show_plan_error(self, text: str) -> None:
        """Why these settings cannot be rendered, in place of the last plan."""
        self.plan_label.setText(f"⚠ {text}")

    def show_time(self, seconds: float, coarse: bool = False) -> None:
        self.time_label.setText(f"{seconds:.2f} s" + (" (coarse preview)" if coarse else ""))

"""Sky panel: the sky model and its parameters, built from the registry's schemas."""
from __future__ import annotations

from PySide6.QtWidgets import QComboBox, QDoubleSpinBox, QFormLayout, QLabel, QSpinBox, QWidget

from ui.panels.common import fit_narrow


def _label(spec) -> str:
    unit = getattr(spec, "unit", "") or ""
    label = getattr(spec, "label", None) or spec.name
    return f"{label} [{unit}]" if unit and unit not in ("-", "1") else label


def _is_integer(spec) -> bool:
    return bool(getattr(spec, "integer", False)) or isinstance(spec.default, int) and not isinstance(spec.default, bool)

NOT_SET = "not set"


class SkyPanel(QWidget):
    """``models``: registry key -> ModelSpec (``.parameters`` of ParameterSpec); "none" is sun only."""

    def __init__(self, settings, models: dict, changed, parent=None):
        super().__init__(parent)
        self.settings = settings
        self.models = models
        self.changed = changed
        self.form = QFormLayout(self)
        self.model_box = QComboBox()
        for key, spec in models.items():
            self.model_box.addItem(getattr(spec, "label", None) or getattr(spec, "name", None) or key, key)
        self.model_box.addItem("None (sun only)", "none")
        self.model_box.setToolTip("Sky luminance distribution")
        # The models' names are long: the box gets the panel's whole width, under its label.
        self.form.addRow(QLabel("Model"))
        self.form.addRow(self.model_box)
        self.description = QLabel()
        self.description.setWordWrap(True)
        self.form.addRow(self.description)
        self.editors: dict = {}
        self._rows: list = []
        self.sync()
        self.model_box.currentIndexChanged.connect(self._model_changed)

    def sync(self) -> None:
        """Show the settings' model and parameters."""
        index = self.model_box.findData(self.settings.sky.model)
        self.model_box.blockSignals(True)
        self.model_box.setCurrentIndex(max(index, 0))
        self.model_box.blockSignals(False)
        self._build_editors()

    def _build_editors(self) -> None:
        for row in self._rows:
            self.form.removeRow(row)
        self._rows.clear()
        self.editors.clear()
        key = self.model_box.currentData()
        spec = self.models.get(key)
        self.description.setText(getattr(spec, "description", "") or "" if spec else "Only the direct sun.")
        if spec is None:
            return
        params = self.settings.sky.parameters
        for p in spec.parameters:
            twin = spec.twin(p.name) if hasattr(spec, "twin") else None
            value = None if twin is not None and twin in params else params.get(p.name, p.default)
            # lowest spinbox value = "not set" (the model derives it, or its twin sets the level)
            optional = p.default is None or twin is not None
            if _is_integer(p):
                editor = QSpinBox()
                lo = int(p.minimum if p.minimum is not None else -10**9)
                editor.setRange(lo - 1 if optional else lo, int(p.maximum if p.maximum is not None else 10**9))
                editor.setValue(int(value) if value is not None else editor.minimum())
            else:
                editor = QDoubleSpinBox()
                lo = float(p.minimum) if p.minimum is not None else -1e12
                hi = float(p.maximum) if p.maximum is not None else 1e12
                step = max((hi - lo) / 100.0, 0.001) if hi - lo < 1e9 else 100.0
                editor.setDecimals(3 if hi - lo < 100 else 1)
                editor.setRange(lo - step if optional else lo, hi)
                editor.setSingleStep(step)
                editor.setValue(float(value) if value is not None else editor.minimum())
            editor.setKeyboardTracking(False)
            if optional:
                editor.setSpecialValueText(NOT_SET)
            editor.setProperty("optional", optional)
            editor.setToolTip(getattr(p, "description", "") or "")
            editor.setObjectName(f"sky_{p.name}")
            editor.valueChanged.connect(lambda v, name=p.name: self._parameter_changed(name, v))
            self.form.addRow(_label(p), editor)
            self._rows.append(editor)
            self.editors[p.name] = editor
        fit_narrow(self)

    def set_model(self, key: str) -> None:
        self.model_box.setCurrentIndex(self.model_box.findData(key))

    def set_parameter(self, name: str, value) -> None:
        self.editors[name].setValue(value)

    def show_parameter(self, name: str, value) -> None:
        """Show a value the settings already hold (set elsewhere), without an edit of its own."""
        editor = self.editors.get(name)
        if editor is not None:
            editor.blockSignals(True)
            editor.setValue(value)
            editor.blockSignals(False)

    def _model_changed(self, _index: int) -> None:
        key = self.model_box.currentData()
        spec = self.models.get(key)
        self.settings.sky.model = key
        # a new model starts from its own defaults (a shared name can mean something else in it),
        # and from the registry's examples where it has none for an input it needs (Perez: D_h, I)
        self.settings.sky.parameters = {p.name: p.default if p.default is not None else p.example
                                        for p in spec.parameters
                                        if p.default is not None or getattr(p, "example", None) is not None} \
            if spec else {}
        self._build_editors()
        self.changed(False)

    def _parameter_changed(self, name: str, value) -> None:
        editor = self.editors[name]
        if editor.property("optional") and value == editor.minimum():
            self.settings.sky.parameters.pop(name, None)
        else:
            self.settings.sky.parameters[name] = value
            spec = self.models.get(self.model_box.currentData())
            twin = spec.twin(name) if spec is not None and hasattr(spec, "twin") else None
            if twin is not None:  # one of a pair sets the level: the other is no longer given
                self.settings.sky.parameters.pop(twin, None)
                other = self.editors[twin]
                other.blockSignals(True)
                other.setValue(other.minimum())
                other.blockSignals(False)
        self.changed(False)

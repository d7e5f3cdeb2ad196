"""Dock panels, one per concern. Each edits a settings object passed in and calls ``changed(live)``.

``live`` is True while a control is being dragged (the app shows a coarse preview) and False
when the edit is complete (the app renders at the chosen accuracy).
"""

"""Settings and waits shared by the GUI tests (the ``make_gui`` fixture is in tests/app/conftest.py)."""
from __future__ import annotations

import numpy as np

from app.settings import Settings

#: How long a GUI test waits for a render [ms].
TIMEOUT_MS = 60000


def small_settings(**accuracy) -> Settings:
    s = Settings()
    s.accuracy.dtheta_deg = s.accuracy.dphi_deg = 15.0
    s.accuracy.shadow_resolution = 256
    s.accuracy.sun_resolution = 512
    for k, v in accuracy.items():
        setattr(s.accuracy, k, v)
    s.display.width, s.display.height = 160, 120
    return s




def settle(qtbot, gui):
    """Wait for the fine render of every edit; fail at once on an error shown in the window."""
    errors = gui.window.error_count
    qtbot.waitUntil(lambda: gui.up_to_date() or (gui.window.error_count > errors and not gui.busy), timeout=TIMEOUT_MS)
    assert gui.window.error_count == errors, gui.window.last_error
    return gui.last_result


def lit(result) -> np.ndarray:
    """The illuminance [lx] of the pixels that show geometry."""
    return result.illuminance[result.mask]


def darkest_upward_pixel(result) -> tuple[int, int]:
    """(column, row) of the darkest lit pixel facing up: on the courtyard, the ground by a wall,
    which sees the wall tops cut through sky elements."""
    import numpy as np

    upward = result.mask & (result.normals[..., 2] > 0.9) & (result.illuminance > 0.0)
    rows, cols = np.nonzero(upward)
    k = int(np.argmin(result.illuminance[rows, cols]))
    return int(cols[k]), int(rows[k])


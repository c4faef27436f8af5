"""A PyBullet client, DIRECT or with the GUI: the one place clients are opened (the backends, the viewer)."""

from __future__ import annotations


def connect(gui: bool) -> int:
    """A new PyBullet client: DIRECT, or the GUI. Without a display the GUI would end the whole process (PyBullet
    calls exit), so that case is refused here with an error."""
    import os
    import sys

    import pybullet as p

    display = os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    if gui and sys.platform.startswith("linux") and not display:
        raise RuntimeError("render_mode='human' opens the PyBullet GUI, which needs a display (DISPLAY is not set); "
                           "use render_mode='rgb_array' on a headless machine")
    client = p.connect(p.GUI if gui else p.DIRECT)
    if client < 0:
        raise RuntimeError("cannot connect to PyBullet" + (" (GUI: is another GUI open?)" if gui else ""))
    return client

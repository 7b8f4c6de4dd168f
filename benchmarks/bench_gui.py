"""GUI drawing rate: frames of both hand views and the plots actually painted per second.

Run under a display, e.g. ``xvfb-run -a -s '-screen 0 1600x1000x24' python benchmarks/bench_gui.py``.
The window is the app's own (default size 1400x860) on the simulated glove at 120 Hz with the shipped
model; the figure is how many times per second the live hand view was painted (the timer asks for
60). It also reports what the device delivered meanwhile, to show the GUI took nothing from it.
Without a display it returns {} (nothing to measure).
"""

from __future__ import annotations

import json
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

WARM_UP_S = 1.5
SIM_URL = "sim://?rate=120"


def bench(seconds: float = 5) -> dict:
    """Median of one-second windows over ``seconds``; keys all start with ``gui_``."""
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        return {}
    import numpy as np

    from gui.app import MainWindow, make_application, wait_until
    from gui.settings import GuiSettings, use_settings_folder
    from realtime.session import LiveSession

    with tempfile.TemporaryDirectory() as settings_dir:
        use_settings_folder(settings_dir)  # the user's remembered window size must not change the figure
        make_application()
        session = LiveSession(SIM_URL)  # the shipped model
        window = MainWindow(session, GuiSettings(), device_url=SIM_URL)
        window.show()
        try:
            if not wait_until(lambda: window.session.snapshot().connected, 30.0):
                return {"gui_error": f"the simulator did not connect: {window.message}"}
            wait_until(lambda: False, WARM_UP_S)
            live, output = window.live_view, window.output_view
            start = (window.session.snapshot(), time.monotonic(), output.frames_drawn)
            rates = []
            for _ in range(max(1, round(seconds))):
                drawn, t = live.frames_drawn, time.monotonic()
                wait_until(lambda: False, 1.0)
                rates.append((live.frames_drawn - drawn) / (time.monotonic() - t))
            snap, elapsed = window.session.snapshot(), time.monotonic() - start[1]
            q1, median, q3 = np.percentile(rates, [25, 50, 75])
            return {
                "gui_fps": float(median),
                "gui_fps_spread": float(q3 - q1),
                "gui_output_view_fps": (output.frames_drawn - start[2]) / elapsed,
                "gui_device_frames_per_s": (snap.device.frames - start[0].device.frames) / elapsed,
                "gui_device_dropped": snap.device.dropped,
                "gui_pipeline_frames_lost": snap.pipeline.frames_lost if snap.pipeline else 0,
                "gui_window": f"{window.width()}x{window.height()}",
                "gui_renderer": window.renderer_text,
            }
        finally:
            window.close()


if __name__ == "__main__":
    print(json.dumps(bench(float(sys.argv[1]) if len(sys.argv) > 1 else 5.0)))

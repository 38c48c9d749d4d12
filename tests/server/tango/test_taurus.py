"""A Taurus TaurusForm (offscreen Qt) on the daemon's axes, database-less: it shows each
axis with its unit and follows a move through change events. HEXAPOD_UPDATE_DOCS=1 saves
the picture as docs/tango-taurus.png."""
import json
import os
import pathlib
import tempfile
import time

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")

import pytest
import tango

from conftest import CONFIG, Daemon, wait_state

AXES = ("x", "y", "z", "theta", "phi", "psi")
SOURCE = pathlib.Path(os.environ.get("HEXAPOD_SOURCE_DIR", pathlib.Path(__file__).parents[3]))


def test_taurus_form_follows_a_move():
    from taurus.external.qt import Qt
    from taurus.qt.qtgui.application import TaurusApplication
    from taurus.qt.qtgui.panel import TaurusForm

    with tempfile.TemporaryDirectory(prefix="hexapodd-taurus-") as tmp:
        # A GUI's rate: one event of an axis every 20 ms at most (server.tango.event_period_s);
        # Taurus 5.0 fed at the estimate rate (~600 z events/s) has crashed in its line edits.
        with open(CONFIG) as f:
            config = json.load(f)
        config["devices"][0]["hexapod"] = str(pathlib.Path(CONFIG).parent / config["devices"][0]["hexapod"])
        config["server"]["tango"] = {"event_period_s": 0.02}
        (pathlib.Path(tmp) / "hexapodd.json").write_text(json.dumps(config))
        d = Daemon(tmp, extra=["--time-scale", "1"], config=str(pathlib.Path(tmp) / "hexapodd.json"))
        try:
            app = TaurusApplication.instance() or TaurusApplication([], cmd_line_parser=None)
            base = f"tango-nodb://127.0.0.1:{d.tango_port}/sim/hexapod/m3"
            form = TaurusForm()
            form.setModel([f"{base}/{a}" for a in AXES] + [f"{base}/state"])
            form.resize(720, 330)
            form.show()

            def pump(seconds):
                end = time.monotonic() + seconds
                while time.monotonic() < end:
                    app.processEvents()
                    time.sleep(0.01)

            def shown(axis):
                value = form[AXES.index(axis)].readWidget()
                return value.text() if hasattr(value, "text") else ""

            pump(1.5)
            def unit(axis):
                widget = form[AXES.index(axis)].unitsWidget()
                return widget.text() if widget is not None and hasattr(widget, "text") else ""

            assert unit("z") == "mm" and unit("theta") == "deg", (unit("z"), unit("theta"))
            before = shown("z")
            proxy = tango.DeviceProxy(d.url())
            proxy.write_attribute("z", 3.0)
            deadline = time.monotonic() + 30
            seen = set()
            while time.monotonic() < deadline and proxy.state() == tango.DevState.MOVING:
                pump(0.05)
                seen.add(shown("z"))
            assert wait_state(proxy, [tango.DevState.ON]) == tango.DevState.ON
            pump(1.0)
            # The label followed the move, not just its end (Taurus takes change events; were it to
            # fall back to its 3 s polling, a 4.5 s move still shows a value on the way).
            on_the_way = {v for v in seen if 0.01 < float(v.split()[0]) < 2.99}
            assert on_the_way, seen
            assert shown("z").startswith("3.0"), (before, shown("z"))
            picture = pathlib.Path(tmp) / "form.png"
            if os.environ.get("HEXAPOD_UPDATE_DOCS") == "1":
                picture = SOURCE / "docs" / "tango-taurus.png"
            assert form.grab().save(str(picture))
            assert picture.stat().st_size > 5000
            form.setModel([])
            form.close()
            pump(0.2)
        finally:
            assert d.stop() == 0, d.stderr_text()

"""The web panel in a real headless Chromium (Debian's chromium, chromium-driver and
python3-selenium): it loads with nothing from outside and no console error, follows a
move started elsewhere, runs a move typed in its form, shows why a target is out of
reach without moving, stops a move started elsewhere within a fraction of a second, and
shows an observer no control it cannot use (docs/panel.md). It saves docs/panel.png, a
screenshot during a move."""
import json
import os
import re
import time

import pytest
from selenium import webdriver
from selenium.webdriver.chrome.service import Service
from selenium.webdriver.common.by import By

from conftest import SOURCE, Client, Daemon, config_with_access, tokens_file

OPERATOR_TOKEN = "0123456789abcdef" * 4


def browser():
    options = webdriver.ChromeOptions()
    for arg in ["--headless=new", "--no-sandbox", "--disable-dev-shm-usage", "--no-proxy-server",
                "--enable-unsafe-swiftshader", "--use-angle=swiftshader", "--window-size=1800,1120",
                "--force-device-scale-factor=1", "--disable-background-networking", "--disable-component-update",
                "--disable-default-apps", "--disable-sync", "--no-first-run", "--disable-features=Translate,OptimizationHints,MediaRouter"]:
        options.add_argument(arg)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL", "performance": "ALL"})
    return webdriver.Chrome(service=Service("/usr/bin/chromedriver"), options=options)


@pytest.fixture(scope="module")
def page(daemon):
    driver = browser()
    driver.get(daemon.url)
    wait_for(lambda: driver.execute_script("return document.querySelectorAll('#axes-table tbody tr').length") == 6)
    wait_for(lambda: text(driver, "state") in ("ON", "STANDBY"))
    yield driver
    driver.quit()


def wait_for(condition, timeout=15, step=0.02):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = condition()
        if value:
            return value
        time.sleep(step)
    raise AssertionError("not within %s s" % timeout)


def text(driver, element_id):
    """What the element says (textContent: as written, not as CSS shows it)."""
    return driver.execute_script("return document.getElementById(arguments[0]).textContent", element_id)


def axis_value(driver, axis):
    cell = driver.find_element(By.CSS_SELECTOR, "tr[data-axis=%s] td.value" % axis).text
    return None if cell in ("", "–") else float(cell)


def type_target(driver, axis, value):
    box = driver.find_element(By.CSS_SELECTOR, "tr[data-axis=%s] input.target" % axis)
    box.clear()
    box.send_keys(str(value))


def severe_console_entries(driver):
    return [e for e in driver.get_log("browser") if e["level"] in ("SEVERE", "WARNING")]


def test_the_page_loads_with_no_outside_request_and_no_console_error(daemon, page):
    time.sleep(1.0)  # the first events, the first frames of the 3D view
    assert severe_console_entries(page) == []
    own = ("http://127.0.0.1:%d/" % daemon.http_port, "ws://127.0.0.1:%d/" % daemon.http_port)
    urls = set()
    for entry in page.get_log("performance"):
        message = json.loads(entry["message"])["message"]
        if message["method"] == "Network.requestWillBeSent":
            urls.add(message["params"]["request"]["url"])
        elif message["method"] == "Network.webSocketCreated":
            urls.add(message["params"]["url"])
    outside = [u for u in urls if not u.startswith(own) and not u.startswith(("data:", "blob:"))]
    assert outside == [], outside
    assert any(u.endswith("/vendor/three.min.js") for u in urls)
    assert any(u.startswith("ws://") for u in urls), urls
    assert page.execute_script("return !!(window.hexapodPanel && window.hexapodPanel.connected)")
    assert text(page, "role") == "operator"


def received(page, plot, series):
    """The values the page has plotted (what its events brought), oldest first."""
    return page.execute_script("return window.hexapodPanel.plots[arguments[0]].series[arguments[1]].v", plot, series)


def test_values_follow_a_move_started_from_another_client(page, client):
    # A stored position and a user limit on x, for the picture (docs/panel.png).
    assert client.command("SavePosition", "aligned")["ok"]
    assert client.ask("write", attr="user_limits", value={"x": [-5, 5]})["ok"]
    z0 = client.read("z")
    assert client.command("MoveTo", {"z": z0 + 8, "theta": 0.05})["ok"]  # about 9.6 s
    wait_for(lambda: text(page, "state") == "MOVING", timeout=10)
    wait_for(lambda: (axis_value(page, "z") or z0) > z0 + 2.5, timeout=15)
    if SOURCE and text(page, "state") == "MOVING":  # the picture of docs/panel.md, mid-move
        page.save_screenshot(os.path.join(SOURCE, "docs", "panel.png"))
    assert client.ask("wait", timeout=60)["state"] == "ON"
    wait_for(lambda: abs(axis_value(page, "z") - client.read("z")) < 2e-6, timeout=10)
    wait_for(lambda: text(page, "state") == "ON", timeout=10)
    # The page saw the way there, not only its end (20 events a second of z, throttled).
    on_the_way = [v for v in received(page, "lin", 2) if z0 + 0.1 < v < z0 + 7.9]
    assert len(on_the_way) >= 20, received(page, "lin", 2)
    assert "State MOVING → ON" in text(page, "log")
    assert "planned" in text(page, "move-summary")
    assert "aligned" in text(page, "positions")
    assert client.command("MoveTo", {"z": z0, "theta": 0})["ok"]
    assert client.ask("wait", timeout=60)["state"] == "ON"


def test_a_move_typed_in_the_form_runs(page, client):
    z0 = client.read("z")
    type_target(page, "z", round(z0 - 0.5, 4))
    wait_for(lambda: "reachable" in text(page, "check") and "planned" in text(page, "check"), timeout=5)
    button = page.find_element(By.ID, "move")
    wait_for(button.is_enabled, timeout=5)
    button.click()
    assert client.ask("wait", timeout=30)["state"] == "ON"
    assert client.read("z") == pytest.approx(z0 - 0.5, abs=2e-3)


def test_an_unreachable_target_shows_its_reasons_and_does_not_move(page, client):
    z0 = client.read("z")
    type_target(page, "z", 100)
    type_target(page, "theta", 10)
    wait_for(lambda: "theta = 10 deg" in text(page, "check"), timeout=5)
    reasons = text(page, "check")
    assert "unreachable" in reasons
    assert "z = 100 mm is above the maximum 40 mm" in reasons
    assert "theta = 10 deg is above the maximum 2 deg" in reasons
    assert "stroke maximum" in reasons  # and the legs'
    button = page.find_element(By.ID, "move")
    assert not button.is_enabled()
    page.execute_script("document.getElementById('move').disabled = false")  # even forced, the daemon refuses
    button.click()
    wait_for(lambda: "MoveTo refused: OUT_OF_RANGE" in text(page, "log"), timeout=5)
    assert client.state() == "ON" and client.read("z") == z0
    page.find_element(By.ID, "clear-targets").click()


def test_stop_on_the_page_stops_a_move_started_elsewhere_within_a_fraction_of_a_second(page, client):
    z0 = client.read("z")
    assert client.command("MoveTo", {"z": z0 + 20})["ok"]  # 20 s at 0.9 mm/s
    wait_for(lambda: text(page, "state") == "MOVING", timeout=5)
    time.sleep(0.5)
    watcher = Client(client.sock.getpeername()[1])
    watcher.sock.settimeout(60)
    watcher.file.write(json.dumps({"id": 1, "op": "wait", "timeout": 60}) + "\n")
    watcher.file.flush()
    page.find_element(By.ID, "stop").click()
    ended = json.loads(watcher.file.readline())
    at_rest = time.time()
    watcher.close()
    assert ended["ok"] and ended["state"] != "MOVING", ended
    # From the press (the page's pointerdown, its wall clock: this machine's) to the
    # daemon's reply, which comes once the drive has its stop command...
    halt = wait_for(lambda: page.execute_script("return window.hexapodPanel.lastHalt"), timeout=5)
    assert halt["name"] == "Stop" and halt["ok"], halt
    assert halt["ms"] < 500, halt
    # ...and to the platform at rest: the orderly stop decelerates the legs at 2 mm/s²
    # from 0.9 mm/s, 0.45 s of it.
    assert at_rest - halt["pressed_epoch_ms"] / 1000 < 1.0, (at_rest, halt)
    assert client.read("z") < z0 + 10  # well short of the target: stopped, not arrived
    wait_for(lambda: "Stop" in text(page, "log"), timeout=5)


def test_stop_and_the_commands_are_always_there_for_an_operator(page):
    stop = page.find_element(By.ID, "stop")
    assert stop.is_displayed() and stop.is_enabled()
    for name in ("Abort", "Home", "Init", "On", "Off"):
        button = page.find_element(By.XPATH, "//button[normalize-space()='%s']" % name)
        assert button.is_displayed()
    assert page.execute_script("return document.body.scrollHeight") > 0
    page.execute_script("window.scrollTo(0, document.body.scrollHeight)")
    assert stop.is_displayed()  # the header stays on screen
    page.execute_script("window.scrollTo(0, 0)")


def limit_box(driver, bound, axis):
    return driver.find_element(By.CSS_SELECTOR, "input[aria-label='user %s %s']" % (bound, axis))


def test_an_empty_user_limit_box_is_no_limit(page, client):
    before = client.read("user_limits")
    try:
        page.execute_script("window.scrollTo(0, document.body.scrollHeight)")
        for axis in ("x", "y", "z", "theta", "phi", "psi"):  # only z's min typed: every other box empty
            for bound in ("min", "max"):
                limit_box(page, bound, axis).clear()
        limit_box(page, "min", "z").send_keys("-1")
        apply = page.find_element(By.CSS_SELECTOR, "tr[data-limits=min] button")
        apply.click()
        wait_for(lambda: "user limits written" in text(page, "log"), timeout=5)
        limits = client.read("user_limits")
        # min -1 alone: z below -1 is refused, above it nothing is (not "max 0": the box was empty).
        assert set(limits) == {"z"}, limits
        assert limits["z"][0] == -1 and limits["z"][1] >= 1e6, limits
        assert client.command("CheckMove", {"z": 2})["result"]["reachable"]
        assert not client.command("CheckMove", {"z": -2})["result"]["reachable"]
        # The open side reads back empty, and the log says what was sent.
        wait_for(lambda: limit_box(page, "min", "z").get_attribute("value") == "-1.0000", timeout=5)
        assert limit_box(page, "max", "z").get_attribute("value") == ""
        assert "no limit on z max" in text(page, "log")
    finally:
        assert client.ask("write", attr="user_limits", value=before)["ok"]
        page.execute_script("window.scrollTo(0, 0)")


def plotted(page, plot, series):
    """A series as the page holds it, a break (NaN) as None."""
    return page.execute_script(
        "return window.hexapodPanel.plots[arguments[0]].series[arguments[1]].v.map(v => Number.isNaN(v) ? null : v)",
        plot, series)


def test_a_frame_change_breaks_the_history_line_instead_of_drawing_a_jump(page, client):
    assert client.state() == "ON"
    z0 = client.read("z")
    try:
        assert client.ask("write", attr="user_frame", value=[0, 0, 27, 0, 0, 0])["ok"]  # the platform stays put
        wait_for(lambda: abs((axis_value(page, "z") or 0) - (z0 - 27)) < 1e-3, timeout=10)
        time.sleep(0.5)  # the frame's own event (at most every 0.25 s)
        z = plotted(page, "lin", 2)
        gaps = [k for k, v in enumerate(z) if v is None]
        assert gaps, z[-20:]
        k = gaps[-1]
        # The break sits between the last reading in the old frame and the first in the new.
        assert abs(z[k - 1] - z0) < 1e-3 and abs(z[k + 1] - (z0 - 27)) < 1e-3, z[max(0, k - 5):k + 5]
        assert all(abs(v - (z0 - 27)) < 1e-3 for v in z[k + 1:]), z[k:]
    finally:
        assert client.ask("write", attr="user_frame", value=[0, 0, 0, 0, 0, 0])["ok"]
        wait_for(lambda: abs((axis_value(page, "z") or 0) - z0) < 1e-3, timeout=10)


def bar_reach(driver, axis):
    """The reach the axis' bar shows (its title: "... reach now LO … HI"), or None."""
    title = driver.execute_script("return document.querySelector('tr[data-axis=' + arguments[0] + '] .bar').title", axis)
    m = re.search(r"reach now (\S+) … (\S+)", title or "")
    return (float(m.group(1)), float(m.group(2))) if m else None


def moving_rows(driver):
    return driver.execute_script("return [...document.querySelectorAll('#axes-table tr.moving')].map((tr) => tr.dataset.axis)")


def test_reach_bars_follow_another_clients_frame_and_only_the_moving_axis_is_marked(page, client):
    """The reach bars follow a frame written by another client (not only the page's own
    writes) and each move's end; during a z move only z's row is marked moving (the
    device's `moving`, issue 26)."""
    assert client.state() == "ON"
    z0 = client.read("z")

    def shows_reach():
        reach = client.command("Reach")["result"]["z"]
        shown = bar_reach(page, "z")
        return shown is not None and abs(shown[0] - reach[0]) < 1e-3 and abs(shown[1] - reach[1]) < 1e-3

    wait_for(shows_reach, timeout=5)
    before = bar_reach(page, "z")
    try:
        assert client.ask("write", attr="user_frame", value=[0, 0, 0.5, 0, 0, 0])["ok"]  # the platform stays put
        wait_for(lambda: abs((axis_value(page, "z") or 0) - (z0 - 0.5)) < 1e-3, timeout=10)
        wait_for(shows_reach, timeout=5)
        assert bar_reach(page, "z")[1] == pytest.approx(before[1] - 0.5, abs=1e-3)
        marked = []
        assert client.command("MoveTo", {"z": z0 + 1.5})["ok"]  # 2 mm up (in the shifted frame), about 2.5 s
        wait_for(lambda: text(page, "state") == "MOVING", timeout=5)
        while text(page, "state") == "MOVING":
            marked.append(moving_rows(page))
            time.sleep(0.02)
        assert client.ask("wait", timeout=30)["state"] == "ON"
        assert ["z"] in marked and all(rows in ([], ["z"]) for rows in marked), marked
        wait_for(lambda: moving_rows(page) == [], timeout=5)
        wait_for(shows_reach, timeout=5)  # at the end of the move
    finally:
        assert client.ask("write", attr="user_frame", value=[0, 0, 0, 0, 0, 0])["ok"]
        assert client.command("MoveTo", {"z": z0})["ok"]
        assert client.ask("wait", timeout=30)["state"] == "ON"
    wait_for(shows_reach, timeout=5)


def test_a_fresh_page_shows_the_last_move(daemon, client):
    z0 = client.read("z")
    assert client.command("MoveTo", {"z": z0 + 0.5})["ok"]
    assert client.ask("wait", timeout=30)["state"] == "ON"
    driver = browser()
    try:
        driver.get(daemon.url)
        wait_for(lambda: "planned" in text(driver, "move-summary"), timeout=15)
        summary = text(driver, "move-summary")
        assert "move complete" in summary and "before this page opened" in summary, summary
        # The plan's six legs (the dashed series 7 to 12) are drawn.
        for leg in range(6):
            assert len(plotted(driver, "move", 6 + leg)) > 10, leg
        assert severe_console_entries(driver) == []
    finally:
        driver.quit()
        assert client.command("MoveTo", {"z": z0})["ok"]
        assert client.ask("wait", timeout=30)["state"] == "ON"


def test_an_observers_page_has_no_move_controls(tmp_path):
    tokens = tokens_file(str(tmp_path / "tokens"), [("alice", "operator", OPERATOR_TOKEN)])
    config = config_with_access(tmp_path, [{"network": "127.0.0.0/8", "role": "observer"}], tokens)
    observer_daemon = Daemon(tmp_path, config=config)
    driver = browser()
    try:
        driver.get(observer_daemon.url)
        wait_for(lambda: text(driver, "role") == "observer")
        wait_for(lambda: driver.execute_script("return document.querySelectorAll('#axes-table tbody tr').length") == 6)
        controls = driver.execute_script(
            "return Array.from(document.querySelectorAll('button, input, select'))"
            ".filter(e => e.offsetParent !== null).map(e => e.id || e.textContent.trim() || e.getAttribute('aria-label'))")
        # What an observer may use: the device list, the 3D view's and the plots' own settings, and the login.
        assert set(controls) <= {"device", "exaggeration", "view-reset", "history-span", "token", "log in"}, controls
        assert not driver.find_element(By.ID, "stop").is_displayed()
        assert driver.find_elements(By.CSS_SELECTOR, "[data-jog]") and \
            not any(b.is_displayed() for b in driver.find_elements(By.CSS_SELECTOR, "[data-jog]"))
        assert "0.0000" in driver.find_element(By.CSS_SELECTOR, "tr[data-frame=user_frame]").text  # frames still shown
        assert severe_console_entries(driver) == []
        # A token that gives the operator role brings the controls.
        driver.find_element(By.ID, "token").send_keys(OPERATOR_TOKEN)
        driver.find_element(By.XPATH, "//button[normalize-space()='log in']").click()
        wait_for(lambda: text(driver, "role") == "operator")
        assert driver.find_element(By.ID, "stop").is_displayed()
        assert "as alice" in text(driver, "user")
    finally:
        driver.quit()
        observer_daemon.stop()

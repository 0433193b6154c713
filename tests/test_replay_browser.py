"""The HTML replay played in a real headless browser (Debian's chromium and chromedriver,
driven by Selenium): it loads with no console error, and moving the slider or pressing play
changes the attitude shown. Skips, saying why, where chromium is not installed (.ci/run installs it)."""
import functools
import shutil
import time

import numpy as np
import pytest

from fwexp import cli, config
from fwexp.envs import make_env
from fwexp.eval import replay_html, rollout
from fwexp.eval.scenarios import Scenario
from test_evaluate import MAKE, build_proportional

CHROMIUM, DRIVER = shutil.which("chromium"), shutil.which("chromedriver")
pytestmark = pytest.mark.skipif(not (CHROMIUM and DRIVER),
                                reason="needs Debian's chromium and chromium-driver (apt-get install -y chromium chromium-driver)")

TURN = Scenario(name="turn", duration_s=2.0, setpoints=({"t_s": 0.0, "roll_deg": 25.0, "pitch_deg": 4.0},
                                                        {"t_s": 1.0, "roll_deg": -10.0}))


@pytest.fixture(scope="module")
def page(tmp_path_factory):
    env = make_env(config.env_kwargs(cli.compose_config("evaluate", [])), episode_s=TURN.duration_s)
    half = functools.partial(build_proportional, {"half_gain": True})
    series = [(label, rollout.fly(env, make(env), TURN, seed=3)) for label, make in (("full", MAKE), ("half </script>", half))]
    env.close()
    return replay_html.write(series, tmp_path_factory.mktemp("replay") / "turn.html", "full vs half — turn\nx8, calm"), series


@pytest.fixture(scope="module")
def browser():
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for arg in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage", "--window-size=1200,1000"):
        options.add_argument(arg)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=Service(DRIVER), options=options)
    yield driver
    driver.quit()


def shown(driver):
    """What the first indicator shows: its roll and pitch, its readout, its pixels."""
    from selenium.webdriver.common.by import By

    canvas = driver.find_elements(By.CSS_SELECTOR, ".ind canvas")[0]
    return (float(canvas.get_attribute("data-roll-deg")), float(canvas.get_attribute("data-pitch-deg")),
            driver.find_elements(By.CSS_SELECTOR, ".readout")[0].text,
            driver.execute_script("return arguments[0].toDataURL()", canvas))


def test_the_page_loads_with_no_console_error_and_the_slider_moves_the_attitude(page, browser):
    from selenium.webdriver.common.by import By
    from selenium.webdriver.common.keys import Keys

    path, series = page
    browser.get(path.as_uri())
    errors = [e for e in browser.get_log("browser") if e["level"] in ("SEVERE", "WARNING")]
    assert errors == []
    labels = [e.text for e in browser.find_elements(By.CSS_SELECTOR, ".ind .label")]
    assert labels == ["full", "half </script>"]  # both controllers, side by side; a label stays text
    assert len(browser.find_elements(By.CSS_SELECTOR, "canvas.chart")) == 4
    flight = series[0][1]
    roll = list(flight.state_names).index("roll_deg")
    start = shown(browser)
    assert start[0] == pytest.approx(flight.states[0, roll], abs=0.01)
    slider = browser.find_element(By.ID, "time")
    slider.send_keys(Keys.ARROW_RIGHT * 100)  # a user's arrow key, pressed 100 times: one sample (10 ms) each
    at_1s = shown(browser)
    assert at_1s[0] == pytest.approx(flight.states[100, roll], abs=0.01)
    assert at_1s[0] != start[0] and at_1s[2] != start[2] and at_1s[3] != start[3]
    assert browser.find_element(By.ID, "clock").text.startswith("t = 1.00 s")
    assert at_1s[0] > 10.0  # banked right: the horizon's right end is raised, ground above the centre on the right
    pixel = browser.execute_script("const c = document.querySelector('.ind canvas'), r = c.width / 2;"
                                   "return Array.from(c.getContext('2d').getImageData(1.8 * r, 0.93 * r, 1, 1).data)")
    assert np.abs(np.array(pixel[:3]) - [0x8b, 0x5a, 0x2b]).sum() < 10
    slider.send_keys(Keys.END)
    assert shown(browser)[0] == pytest.approx(flight.states[-1, roll], abs=0.01)
    assert [e for e in browser.get_log("browser") if e["level"] == "SEVERE"] == []


def test_play_advances_the_time_shown(page, browser):
    from selenium.webdriver.common.by import By
    from selenium.webdriver.common.keys import Keys

    path, _ = page
    browser.get(path.as_uri())
    browser.find_element(By.ID, "time").send_keys(Keys.HOME)
    before = shown(browser)
    browser.find_element(By.ID, "play").click()
    deadline = time.monotonic() + 10.0  # a wait bounded in time, not a timing assertion
    while shown(browser)[0] == before[0] and time.monotonic() < deadline:
        time.sleep(0.05)
    assert shown(browser)[0] != before[0]
    assert browser.find_element(By.ID, "play").text in ("pause", "play")
    assert [e for e in browser.get_log("browser") if e["level"] == "SEVERE"] == []


def test_a_link_to_a_moment_opens_there(page, browser):
    from selenium.webdriver.common.by import By

    path, series = page
    roll = series[0][1].states[:, list(series[0][1].state_names).index("roll_deg")]
    for fragment, sample in (("#t=1.5", 150), ("#t=99", len(roll) - 1)):
        browser.get("about:blank")
        browser.get(path.as_uri() + fragment)
        assert shown(browser)[0] == pytest.approx(roll[sample], abs=0.01)
    assert browser.find_element(By.ID, "time").get_attribute("value") == str(len(roll) - 1)

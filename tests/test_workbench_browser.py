"""``ocl workbench`` in a real headless Chromium, driven as a user drives it.

The page is viser's React client over a websocket. Controls are set through the page's DOM
over CDP with real input events: a control is found by its label's text (viser writes
``<label>`` beside every input), its input is focused and typed into with
``Input.insertText`` (the same events as typing; React's ``onChange`` sends the value to the
server), a dropdown's input and then its option are clicked, and buttons and folder headers
are clicked with mouse events at their centre. Nothing reaches into the client's own state,
so the test sees what a user sees. Every wait is a condition polled up to a generous
deadline (screenshots of the software-rendered canvas take seconds on a loaded machine);
nothing asserts wall time.
"""

from __future__ import annotations

import json
import re
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
from _browser import Browser, canvas_region, drawn, free_port, local, pixels
from _cli import TINY_SET

WAIT = 240.0
"""s: the longest any condition is waited for (a plan or an episode on a loaded machine)."""

ROW = ("(name) => { const l = [...document.querySelectorAll('label')]"
       ".find(e => e.textContent === name); if (!l) return null; let row = l;"
       " for (let i = 0; i < 8 && row && !row.querySelector("
       "'input:not([type=hidden]), textarea, [role=slider]'); i++) row = row.parentElement;"
       " return row; }")
"""The row of the control labelled ``name`` (its label and its input)."""


def control(name: str, what: str = "input:not([type=hidden]), textarea") -> str:
    """JavaScript: the input of the control labelled ``name``."""
    return f"(({ROW})({json.dumps(name)}))?.querySelector({json.dumps(what)})"


def button(text: str) -> str:
    return (f"[...document.querySelectorAll('button')]"
            f".find(e => e.textContent.trim() === {json.dumps(text)})")


def folder(label: str) -> str:
    """A folder's header (viser: a paper whose first text is the label)."""
    return (f"[...document.querySelectorAll('.mantine-Paper-root')].find(e => e.firstChild &&"
            f" e.firstChild.nodeType === 3 && e.firstChild.textContent === {json.dumps(label)})")


def page_has(text: str) -> str:
    return f"document.body.innerText.includes({json.dumps(text)})"


def set_text(browser: Browser, name: str, text: str, folder_label: str | None = None) -> None:
    """Type ``text`` into the control ``name`` (opening its folder first if it is shut)."""
    if folder_label is not None and not browser.evaluate(
            f"!!({control(name)}) && ({control(name)}).offsetParent !== null"):
        browser.click(folder(folder_label))
        browser.wait_for(f"!!({control(name)}) && ({control(name)}).offsetParent !== null",
                         WAIT)
    browser.type_into(control(name), text)
    browser.wait_for(f"({control(name)}).value === {json.dumps(text)}", WAIT)


def choose(browser: Browser, name: str, option: str) -> None:
    """Pick ``option`` in the dropdown ``name``: click it open, click the option."""
    browser.click(control(name))
    listbox = (f"document.getElementById(({control(name)}).getAttribute('aria-controls'))")
    opt = (f"[...({listbox})?.querySelectorAll('[role=option]') ?? []]"
           f".find(e => e.textContent === {json.dumps(option)})")
    browser.wait_for(f"!!({opt})", WAIT)
    browser.click(opt)
    browser.wait_for(f"({control(name)}).value === {json.dumps(option)}", WAIT)


def press(browser: Browser, text: str) -> None:
    browser.wait_for(f"!!({button(text)}) && !({button(text)}).disabled", WAIT)
    browser.click(button(text))


def canvas(browser: Browser, path: Path) -> Any:
    return canvas_region(pixels(browser.screenshot(path)))


def changed(a: Any, b: Any) -> int:
    return int((np.abs(a - b).sum(axis=-1) > 60).sum())


def wait_for_picture(browser: Browser, path: Path, ok: Any, what: str) -> Any:
    """Screenshots until ``ok(region)``; the region."""
    deadline = time.monotonic() + WAIT
    while True:
        region = canvas(browser, path)
        if ok(region):
            return region
        assert time.monotonic() < deadline, what
        browser.wait(0.5)


def test_move_a_control_plan_compare_execute_and_interrupt(tmp_path: Path,
                                                           chromium: str) -> None:
    port = free_port()
    proc = subprocess.Popen([sys.executable, "-m", "ocl.cli", "workbench", "--port", str(port),
                             "--save", str(tmp_path / "saved.yaml"), *TINY_SET],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            cwd=tmp_path)
    try:
        line = proc.stdout.readline()
        m = re.search(r"http://127\.0\.0\.1:(\d+)/", line)
        assert m, (line, proc.stderr.read() if proc.poll() is not None else "")
        with Browser(executable=chromium) as browser:
            browser.goto(m.group(0))
            browser.wait_for(page_has("settings valid"), WAIT)
            rest = wait_for_picture(browser, tmp_path / "rest.png", drawn,
                                    "the scene is not drawn")

            # A value the rules refuse: the rule's one line, and plan starts nothing.
            set_text(browser, "sto_s", "0", "search")
            browser.wait_for(page_has("refused: workbench: planner parameter sto_s: expected "
                                      "an integer in [1, 4096] or null, got 0"), WAIT)
            browser.click(button("plan"))
            browser.wait_for(page_has("not started: a setting is refused"), WAIT)
            set_text(browser, "sto_s", "2")
            browser.wait_for(page_has("settings valid"), WAIT)

            # Plan: the numbers in the panel, the plan's path and samples in the picture.
            press(browser, "plan")
            browser.wait_for(page_has("planned OCL"), WAIT)
            assert browser.evaluate(page_has("E^r_e")) and browser.evaluate(page_has("J_R"))
            planned = wait_for_picture(browser, tmp_path / "planned.png",
                                       lambda r: changed(r, rest) > 150,
                                       "the plan did not change the picture")
            assert drawn(planned)

            # Keep it as A, move a control (the n_c slider's number box), plan B.
            press(browser, "keep as A")
            browser.wait_for(page_has("kept as A"), WAIT)
            set_text(browser, "n_c", "3", "metrics")
            press(browser, "plan")
            browser.wait_for(page_has("B differs from A: n_c 2 → 3"), WAIT)
            assert browser.evaluate(page_has("A (kept)")) and browser.evaluate(
                page_has("B (latest)"))

            # The optimiser's folder follows the optimiser chosen.
            choose(browser, "optimizer", "cem")
            browser.wait_for(f"!!({control('elites')})", WAIT)
            assert not browser.evaluate(f"!!({control('noise_decay')})")

            # Execute: the episode's numbers, then the time slider moves the picture.
            press(browser, "execute")
            browser.wait_for(page_has("executed OCL"), WAIT)
            step = control("step", "[role=slider]")
            browser.wait_for(f"!!({step})", WAIT)
            before = wait_for_picture(browser, tmp_path / "executed.png", drawn,
                                      "the episode is not drawn")
            browser.evaluate(f"({step}).focus()")
            browser.press("End", 35)
            last = browser.wait_for(f"({step}).getAttribute('aria-valuemax') === "
                                    f"({step}).getAttribute('aria-valuenow') && "
                                    f"({step}).getAttribute('aria-valuenow')", WAIT)
            browser.wait_for(page_has(f"step {last} of {last}"), WAIT)
            wait_for_picture(browser, tmp_path / "end.png",
                             lambda r: changed(r, before) > 150,
                             "moving the time slider did not change the picture")

            # Save: the settings as a config file.
            set_text(browser, "config file", str(tmp_path / "saved.yaml"), "save")
            press(browser, "save config")
            said = f"{page_has('wrote')} || {page_has('not saved')}"
            try:
                browser.wait_for(said, 30.0)
            except TimeoutError:  # a click the loaded page dropped: the same user clicks again
                press(browser, "save config")
                browser.wait_for(said, WAIT)
            assert browser.evaluate(page_has("wrote")), browser.evaluate(
                "document.body.innerText")[-2000:]
            assert (tmp_path / "saved.yaml").is_file()

            assert browser.console_errors() == []
            assert [u for u in browser.requested_urls() if not local(u)] == []

            # Ctrl-C while an episode runs: cancelled, every thread joined, one line.
            press(browser, "execute")
            browser.wait(0.5)
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=WAIT)
    assert proc.returncode == 130 and err == "ocl: interrupted\n", (proc.returncode, err)

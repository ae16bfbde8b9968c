"""`soie reproduce` writes one self-contained page; a headless browser loads every image."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

import pytest

from soie.cli import main
from soie.report.reproduce import reproduce

BROWSER_FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]


def _browser() -> str:
    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return path
    if os.environ.get("SOIE_REQUIRE_BROWSER"):
        pytest.fail("no headless Chromium found: apt-get install chromium (.ci/run does)")
    pytest.skip("no Chromium on this machine (CI installs it and sets SOIE_REQUIRE_BROWSER)")


@pytest.fixture(scope="module")
def report_dir(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("report")
    reproduce(out, quick=True, seed=0, progress=False)
    return out


def test_report_is_self_contained_with_the_side_by_side_table(report_dir: Path) -> None:
    page = (report_dir / "report.html").read_text()
    assert "paper and soie side by side" in page
    # Every image is embedded; nothing is fetched from elsewhere.
    assert re.findall(r"<img [^>]*src=\"(?!data:image/png;base64,)", page) == []
    assert len(re.findall(r"<img ", page)) >= 12
    assert "version of numpy" in page and "seed" in page
    summary = json.loads((report_dir / "summary.json").read_text())
    assert summary["map"]["stiffness_Nm_per_rad"]["SN"] == pytest.approx(30.79, rel=5e-3)
    for part in ("robot_robot", "human_human", "human_robot", "beyond"):
        assert part in summary
    assert "seconds" in summary
    assert (report_dir / "results.md").read_text().startswith("# Paper and soie")


def test_every_image_loads_in_headless_chromium(report_dir: Path) -> None:
    browser = _browser()
    url = (report_dir / "report.html").resolve().as_uri()
    with tempfile.TemporaryDirectory() as profile:
        dom = subprocess.run(
            [
                browser,
                *BROWSER_FLAGS,
                f"--user-data-dir={profile}",
                "--virtual-time-budget=10000",
                "--dump-dom",
                url,
            ],
            capture_output=True,
            text=True,
            timeout=120,
        ).stdout
    m = re.search(r'data-images-loaded="(\d+)/(\d+)"', dom)
    assert m, "the page's load script did not run"
    loaded, total = int(m.group(1)), int(m.group(2))
    assert total >= 12 and loaded == total
    shot = report_dir / "screenshot.png"
    with tempfile.TemporaryDirectory() as profile:
        subprocess.run(
            [
                browser,
                *BROWSER_FLAGS,
                f"--user-data-dir={profile}",
                "--window-size=1200,2000",
                f"--screenshot={shot}",
                url,
            ],
            capture_output=True,
            timeout=120,
        )
    # A rendered page, not a blank one: PNG header and a non-trivial size.
    assert shot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and shot.stat().st_size > 20_000


#: The first screen a reader sees (issue: the report opens with its summary on one screen).
SCREEN = (1400, 900)


def test_the_summary_figure_is_on_the_first_screen(report_dir: Path) -> None:
    browser = _browser()
    url = (report_dir / "report.html").resolve().as_uri()
    w, h = SCREEN
    with tempfile.TemporaryDirectory() as profile:
        dom = subprocess.run(
            [
                browser,
                *BROWSER_FLAGS,
                f"--user-data-dir={profile}",
                f"--window-size={w},{h}",
                "--virtual-time-budget=10000",
                "--dump-dom",
                url,
            ],
            capture_output=True,
            text=True,
            timeout=120,
        ).stdout
    # The page's own script measured the claims matrix's box where the browser laid it out.
    m = re.search(r'data-summary-figure="(-?\d+),(-?\d+),(\d+),(\d+)"', dom)
    assert m, "the summary figure was not laid out"
    left, top, width, height = map(int, m.groups())
    assert width > 300 and height > 300  # a figure one can see, not a speck
    assert left >= 0 and top >= 0 and left + width <= w and top + height <= h
    # The verdict paragraphs and the thumbnails come before the long tables.
    page = (report_dir / "report.html").read_text()
    assert page.index("The paper's claims, per reading") < page.index("side by side")
    assert page.index("class='thumbs'") < page.index("side by side")
    assert page.index("version of numpy") > page.index("id='part-claims'")
    shot = Path(os.environ.get("SOIE_DOCS_SCREENSHOTS", report_dir)) / "report_first_screen.png"
    with tempfile.TemporaryDirectory() as profile:
        subprocess.run(
            [
                browser,
                *BROWSER_FLAGS,
                f"--user-data-dir={profile}",
                f"--window-size={w},{h}",
                f"--screenshot={shot}",
                url,
            ],
            capture_output=True,
            timeout=120,
        )
    assert shot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and shot.stat().st_size > 20_000


def test_the_committed_first_screen_is_a_screenshot_of_that_size() -> None:
    # Written by the test above with SOIE_DOCS_SCREENSHOTS=docs/img (docs/howto/report.md).
    png = Path(__file__).parents[2] / "docs" / "img" / "report_first_screen.png"
    data = png.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    width, height = int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")
    assert (width, height) == SCREEN


def test_reproduce_rejects_bad_input(tmp_path, capsys) -> None:
    afile = tmp_path / "file"
    afile.write_text("x")
    assert main(["reproduce", "--out", str(afile), "--parts", "map", "--no-progress"]) == 2
    assert "not a folder" in capsys.readouterr().err

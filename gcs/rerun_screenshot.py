"""Render a recording as the rerun viewer shows it, to a PNG, without a display.

    .venv/bin/python -m gcs.rerun_screenshot runs/demo-*/demo.rrd docs/images/demo.png

Runs the viewer itself (`rerun FILE --screenshot-to OUT`) on a virtual X screen (`xvfb-run`)
with Mesa's software Vulkan renderer: Debian packages `xvfb`, `xauth` and `mesa-vulkan-drivers`
(`.ci/run` installs them). What the picture shows is what a person opening the file sees: the
recording's own blueprint, the time cursor following the newest data.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from gcs.rrd_files import RrdError, rerun_binary

DEBIAN_PACKAGES = ("xvfb", "xauth", "mesa-vulkan-drivers")


class ScreenshotUnavailable(RuntimeError):
    """The tools to render are missing here (the reason says which)."""


def missing_tools() -> str:
    """Why a screenshot cannot be taken here, or '' when it can."""
    if shutil.which("xvfb-run") is None:
        return f"xvfb-run not found (apt-get install {' '.join(DEBIAN_PACKAGES)})"
    try:
        rerun_binary()
    except RrdError as exc:
        return str(exc)
    return ""


def screenshot(
    rrd_path: str | Path,
    png_path: str | Path,
    *,
    width_px: int = 1600,
    height_px: int = 1000,
    timeout_s: float = 180.0,
) -> Path:
    """Render rrd_path to png_path at width_px x height_px; the PNG's path.

    FileNotFoundError for a missing recording, ScreenshotUnavailable when the tools are missing,
    RuntimeError (with the viewer's last output) when the viewer wrote no picture."""
    src, out = Path(rrd_path), Path(png_path)
    if not src.is_file():
        raise FileNotFoundError(f"{src}: no such recording")
    if not (100 <= width_px <= 8000 and 100 <= height_px <= 8000):
        raise ValueError(f"screen {width_px}x{height_px} px outside 100..8000")
    reason = missing_tools()
    if reason:
        raise ScreenshotUnavailable(reason)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.unlink(missing_ok=True)
    cmd = [
        "xvfb-run",
        "-a",
        "-s",
        f"-screen 0 {width_px}x{height_px}x24",
        rerun_binary(),
        str(src),
        "--screenshot-to",
        str(out),
    ]
    # A state directory of its own: the viewer persists window sizes and blueprints per
    # application, which would leak into the picture (and a person's viewer into ours).
    with tempfile.TemporaryDirectory(prefix="rerun_screenshot_") as state:
        env = {**os.environ, "HOME": state, "XDG_DATA_HOME": state, "XDG_CONFIG_HOME": state}
        try:
            done = subprocess.run(
                cmd, capture_output=True, text=True, timeout=timeout_s, env=env, check=False
            )
        except subprocess.TimeoutExpired as exc:
            raise RuntimeError(f"the viewer took more than {timeout_s:g} s") from exc
    if done.returncode != 0 or not out.is_file():
        tail = (done.stdout + done.stderr).strip().splitlines()[-5:]
        raise RuntimeError(f"no screenshot (exit {done.returncode}): " + " | ".join(tail))
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("rrd", type=Path)
    parser.add_argument("png", type=Path)
    parser.add_argument("--width", type=int, default=1600, help="screen width, px")
    parser.add_argument("--height", type=int, default=1000, help="screen height, px")
    args = parser.parse_args(argv)
    try:
        out = screenshot(args.rrd, args.png, width_px=args.width, height_px=args.height)
    except (FileNotFoundError, ValueError, RuntimeError) as exc:
        print(f"rerun_screenshot: {exc}", file=sys.stderr)
        return 1
    print(out)
    return 0


if __name__ == "__main__":
    sys.exit(main())

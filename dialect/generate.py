"""Generate the dialect's Python module (and, on request, C headers) with pymavlink's mavgen.

The generated Python module is committed (dialect/generated/ultraswarm.py) so that the onboard
autopilot needs no generator at run time; tests/contract/test_dialect.py fails when it is stale.

    python -m dialect.generate            # rewrite dialect/generated/ultraswarm.py
    python -m dialect.generate --c OUT    # C headers for the MCU side into OUT
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
from pathlib import Path

import pymavlink
from pymavlink.generator import mavgen

DIALECT_DIR = Path(__file__).resolve().parent
XML_PATH = DIALECT_DIR / "ultraswarm.xml"
GENERATED_PY = DIALECT_DIR / "generated" / "ultraswarm.py"
PYMAVLINK_XML_DIR = Path(pymavlink.__file__).resolve().parent / "dialects" / "v20"
# development.xml (AVAILABLE_MODES and friends) includes common.xml -> standard.xml -> minimal.xml.
INCLUDED_XML = ("development.xml", "common.xml", "standard.xml", "minimal.xml")


def _staged_xml(workdir: Path) -> Path:
    """Copy our XML beside pymavlink's copies of the files it includes (mavgen resolves includes
    relative to the including file)."""
    for name in INCLUDED_XML:
        shutil.copy(PYMAVLINK_XML_DIR / name, workdir / name)
    staged = workdir / XML_PATH.name
    shutil.copy(XML_PATH, staged)
    return staged


def _run_mavgen(language: str, output: Path, workdir: Path) -> None:
    opts = mavgen.Opts(
        str(output),
        wire_protocol=mavgen.mavparse.PROTOCOL_2_0,
        language=language,
        validate=True,
        strict_units=True,
    )
    if not mavgen.mavgen(opts, [str(_staged_xml(workdir))]):
        raise RuntimeError(f"mavgen failed for {XML_PATH} ({language})")


def generate_python_source() -> str:
    """The Python module mavgen makes from the dialect, as text."""
    with tempfile.TemporaryDirectory() as tmp:
        workdir = Path(tmp)
        out = workdir / "ultraswarm.py"
        _run_mavgen("Python3", out, workdir)
        return out.read_text()


def generate_c_headers(out_dir: Path) -> Path:
    """C headers for every message of the dialect; returns the dialect's header directory."""
    with tempfile.TemporaryDirectory() as tmp:
        _run_mavgen("C", out_dir, Path(tmp))
    return out_dir / "ultraswarm"


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawTextHelpFormatter
    )
    parser.add_argument("--c", type=Path, metavar="OUT", help="write C headers into OUT instead")
    args = parser.parse_args()
    if args.c:
        print(generate_c_headers(args.c))
        return
    GENERATED_PY.write_text(generate_python_source())
    print(GENERATED_PY)


if __name__ == "__main__":
    main()

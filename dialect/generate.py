"""Generate the dialect's Python module (and, on request, C headers) with pymavlink's mavgen.

The generated Python module is committed (dialect/generated/ultraswarm.py) so that the onboard
autopilot needs no generator at run time; tests/contract/test_dialect.py fails when it is stale.

One fix is applied to what mavgen produces: pymavlink's `check_signature` stores a packet's
signing timestamp before it checks the signature, so one forged packet with a timestamp hours
ahead makes every genuine packet of that stream "old" until the forged time has passed (a lockout
from outside). Ours verifies the signature first; only a genuine packet moves any link state.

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


# The start of the generated check_signature, up to the decode() that follows it.
_CHECK_SIGNATURE_START = (
    "    def check_signature(self, msgbuf: bytearray, srcSystem: int, srcComponent: int) -> bool:\n"
)
_CHECK_SIGNATURE_END = "    def decode(self, msgbuf: bytearray) -> MAVLink_message:\n"
_VERIFIED_CHECK_SIGNATURE = (
    _CHECK_SIGNATURE_START
    + '''\
        """check signature on incoming message: the signature first, then the timestamp; only a
        genuine packet updates the stream timestamps (UltraSwarm: dialect/generate.py)"""
        assert self.signing.secret_key is not None

        h = hashlib.new("sha256")
        h.update(self.signing.secret_key)
        h.update(msgbuf[:-6])
        if not hmac.compare_digest(h.digest()[:6], bytes(msgbuf[-6:])):
            logger.info("sig mismatch")
            return False

        link_id = msgbuf[-13]
        tbytes: Tuple[int, int] = self.mav_sign_unpacker.unpack(msgbuf[-12:-6])
        tlow, thigh = tbytes
        timestamp = tlow + (thigh << 32)
        stream_key = (link_id, srcSystem, srcComponent)
        last = self.signing.stream_timestamps.get(stream_key)
        if last is not None:
            if timestamp <= last:
                logger.info("old timestamp")
                return False
        elif timestamp + 6000 * 1000 < self.signing.timestamp:
            # a new stream more than a minute behind our own timestamp: a replay
            logger.info("bad new stream")
            return False
        self.signing.stream_timestamps[stream_key] = timestamp
        # the timestamp we next send with is the max of the received one and our own
        self.signing.timestamp = max(self.signing.timestamp, timestamp)
        return True

'''
)


def verify_signature_first(source: str) -> str:
    """source with mavgen's check_signature replaced by one that verifies before it stores
    (see the module docstring). Raises RuntimeError when mavgen's output no longer has the
    function where we expect it, so a pymavlink upgrade cannot silently drop the fix."""
    start = source.find(_CHECK_SIGNATURE_START)
    end = source.find(_CHECK_SIGNATURE_END, start)
    if start < 0 or end < 0 or source.count(_CHECK_SIGNATURE_START) != 1:
        raise RuntimeError("mavgen output changed: check_signature not found once; review the fix")
    if "\nimport hashlib\n" not in source:
        raise RuntimeError("mavgen output changed: no 'import hashlib'; review the fix")
    source = source.replace("\nimport hashlib\n", "\nimport hashlib\nimport hmac\n", 1)
    start = source.find(_CHECK_SIGNATURE_START)
    end = source.find(_CHECK_SIGNATURE_END, start)
    return source[:start] + _VERIFIED_CHECK_SIGNATURE + source[end:]


def generate_python_source() -> str:
    """The Python module mavgen makes from the dialect, with the signing fix, as text."""
    with tempfile.TemporaryDirectory() as tmp:
        workdir = Path(tmp)
        out = workdir / "ultraswarm.py"
        _run_mavgen("Python3", out, workdir)
        return verify_signature_first(out.read_text())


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

"""The layer rules (docs/architecture.md §2), checked on the source so a forbidden import fails
the suite rather than a review. The checker is tests/import_graph.py (ast, nothing imported);
a rule breach is reported as the chain of import lines that leads to it."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests import import_graph
from tests.import_graph import Rule

pytestmark = pytest.mark.unit

# What makes code a runtime shell rather than pure core: the autopilot's process loop, its
# links and its MAVLink side, the dialect, and every way to talk, wait, spawn or read a clock.
RUNTIME = (
    "autopilot.runtime",
    "autopilot.hal.udp_lockstep",
    "autopilot.hal.serial_link",
    "autopilot.mavlink",
    "dialect",
    "pymavlink",
    "socket",
    "socketserver",
    "select",
    "selectors",
    "asyncio",
    "threading",
    "multiprocessing",
    "concurrent",
    "subprocess",
    "time",
)
# The commander is the module autopilot/commander.py or the package autopilot/commander/: the
# dotted prefix covers both (and not autopilot.commander_api).
PURE_CORE = (
    "autopilot.estimation",
    "autopilot.control",
    "autopilot.guidance",
    "autopilot.commander",
    "flightcore",
)
VEHICLE = ("autopilot", "dialect", "flightcore")

RULES = (
    Rule("pure core imports no runtime, dialect, socket, thread or clock", PURE_CORE, RUNTIME),
    Rule(
        "flightcore imports numpy and the standard library only",
        ("flightcore",),
        allowed_only=True,
        allowed=("numpy", "flightcore"),
    ),
    Rule("the GCS imports neither the autopilot nor SITL", ("gcs",), ("autopilot", "sitl")),
    Rule(
        "the autopilot imports neither SITL, GCS, design, JSBSim nor rerun",
        ("autopilot",),
        ("sitl", "gcs", "design", "jsbsim", "rerun"),
    ),
    Rule("SITL never imports the GCS", ("sitl",), ("gcs",)),
    Rule(
        "the dialect imports nothing of ours",
        ("dialect",),
        ("autopilot", "sitl", "gcs", "ultraswarm", "design", "flightcore"),
    ),
    Rule("nothing on the vehicle imports design", VEHICLE, ("design",)),
)


@pytest.fixture(scope="module")
def graph() -> import_graph.ImportGraph:
    return import_graph.build()


@pytest.mark.parametrize("rule", RULES, ids=[r.name for r in RULES])
def test_layer_rule_holds(graph: import_graph.ImportGraph, rule: Rule) -> None:
    found = import_graph.violations(graph, rule)
    assert not found, "\n".join(found)


def test_every_rule_covers_modules_that_exist(graph: import_graph.ImportGraph) -> None:
    """A rule whose importers match nothing (a renamed package) would pass vacuously."""
    for rule in RULES:
        importers = [m for m in graph.modules if import_graph._matches(m, rule.importers)]
        assert importers, f"{rule.name}: no module matches"


def _write(root: Path, files: dict[str, str]) -> None:
    for rel, text in files.items():
        path = root / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)


def test_a_forbidden_import_is_reported(tmp_path: Path) -> None:
    """The checker on a small tree: a guidance module that reaches a socket through a helper,
    a GCS module importing the autopilot lazily, a flightcore module importing scipy."""
    _write(
        tmp_path,
        {
            "autopilot/__init__.py": "",
            "autopilot/guidance/__init__.py": "",
            "autopilot/guidance/hold.py": "from autopilot import helper\n",
            "autopilot/helper.py": "import socket\n",
            "autopilot/mavlink/__init__.py": "",
            "gcs/__init__.py": "",
            "gcs/fleet.py": "def f():\n    from autopilot.mavlink import x\n",
            "flightcore/__init__.py": "",
            "flightcore/geodesy.py": "import math\nimport numpy as np\nimport scipy\n",
        },
    )
    tree = import_graph.build(tmp_path)
    found = {rule.name: import_graph.violations(tree, rule) for rule in RULES}
    assert found[RULES[0].name] == [
        f"{RULES[0].name}: autopilot/guidance/hold.py:1: autopilot.guidance.hold imports "
        "autopilot.helper -> autopilot/helper.py:1: autopilot.helper imports socket"
    ]
    assert found[RULES[1].name] == [
        f"{RULES[1].name}: flightcore/geodesy.py:3: flightcore.geodesy imports scipy"
    ]
    assert found[RULES[2].name] == [
        f"{RULES[2].name}: gcs/fleet.py:2: gcs.fleet imports autopilot.mavlink"
    ]
    assert not any(found[r.name] for r in RULES[3:])


def test_a_clean_tree_passes(tmp_path: Path) -> None:
    _write(
        tmp_path,
        {
            "autopilot/__init__.py": "",
            "autopilot/guidance/__init__.py": "",
            "autopilot/guidance/hold.py": "import math\nfrom flightcore import rotation\n",
            "flightcore/__init__.py": "",
            "flightcore/rotation.py": "import numpy as np\n",
            "gcs/__init__.py": "",
            "gcs/fleet.py": "from flightcore.rotation import q\nimport pymavlink\n",
        },
    )
    tree = import_graph.build(tmp_path)
    assert [v for rule in RULES for v in import_graph.violations(tree, rule)] == []

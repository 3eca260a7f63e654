"""No import cycles among our modules: a module that needs a helper of its importer takes it from
where the helper belongs. Lazy and TYPE_CHECKING imports count (tests/import_graph.py)."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests import import_graph

pytestmark = pytest.mark.unit


def test_our_modules_have_no_import_cycle() -> None:
    graph = import_graph.build()
    found = import_graph.cycles(graph)
    assert not found, "\n".join(import_graph.describe_cycle(graph, c) for c in found)


def test_a_cycle_hidden_in_a_function_is_found(tmp_path: Path) -> None:
    pkg = tmp_path / "gcs"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("from gcs.fleet import Fleet\n")
    (pkg / "fleet.py").write_text("class Fleet:\n    def up(self):\n        from . import proto\n")
    (pkg / "proto.py").write_text("from gcs.fleet import Fleet\nfrom gcs import util\n")
    (pkg / "util.py").write_text("import gcs.util\n")
    graph = import_graph.build(tmp_path)
    assert import_graph.cycles(graph) == [["gcs.fleet", "gcs.proto"], ["gcs.util"]]
    assert import_graph.describe_cycle(graph, ["gcs.fleet", "gcs.proto"]) == (
        "gcs.fleet <-> gcs.proto\n"
        "  gcs/fleet.py:3: gcs.fleet imports gcs.proto\n"
        "  gcs/proto.py:1: gcs.proto imports gcs.fleet"
    )

"""The module rule of docs/architecture.md: a src/ module includes only the modules below it,
and the bindings include only the public headers. Fails on an upward edge."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
# module -> modules it may include (besides itself and the public include/hitscan headers)
ALLOWED = {
    "geometry": set(),
    "parallel": set(),
    "simd": set(),
    "layouts": {"geometry"},
    "builders": {"geometry", "layouts", "parallel"},
    "optimize": {"geometry", "layouts", "builders", "parallel"},
    "traversal": {"geometry", "layouts", "simd"},
    "metrics": {"geometry", "layouts", "builders", "parallel", "traversal"},  # cost_model.hpp
    "cuda": {"geometry", "layouts", "traversal"},
    "query": {"geometry", "parallel", "layouts", "builders", "optimize", "traversal", "metrics",
              "simd", "cuda"},
}
# Public headers, layered too: the value types, options and errors are for every module; the
# API of a built structure (Accel) only for the query layer, which implements it.
PUBLIC_FOR_ALL = {"hitscan/types.hpp", "hitscan/error.hpp", "hitscan/options.hpp",
                  "hitscan/mesh.hpp", "hitscan/version.hpp"}
PUBLIC_ALLOWED = {m: PUBLIC_FOR_ALL | ({"hitscan/accel.hpp", "hitscan/hitscan.hpp", "hitscan/instances.hpp"}
                                       if m == "query" else set()) for m in ALLOWED}
INCLUDE = re.compile(r'^\s*#\s*include\s*"([^"]+)"', re.M)


def includes(path: Path) -> list[str]:
    return INCLUDE.findall(path.read_text())


def test_src_modules_respect_the_dependency_rule():
    violations = []
    for path in sorted((ROOT / "src").rglob("*.[ch]pp")) + sorted((ROOT / "src").rglob("*.cu")):
        module = path.relative_to(ROOT / "src").parts[0]
        assert module in ALLOWED, f"new module src/{module}: add it to ALLOWED and to the docs"
        for inc in includes(path):
            target = inc.split("/")[0]
            if target == "hitscan":
                if inc in PUBLIC_ALLOWED[module]:
                    continue
            elif target == module or target in ALLOWED[module]:
                continue
            violations.append(f"{path.relative_to(ROOT)} includes {inc}")
    assert not violations, "upward or unknown includes:\n" + "\n".join(violations)


def test_public_headers_and_bindings_include_only_public_headers():
    paths = list((ROOT / "include").rglob("*.hpp")) + list((ROOT / "python" / "bindings").glob("*"))
    bindings_own = {p.name for p in (ROOT / "python" / "bindings").glob("*.hpp")}
    bad = [f"{p.relative_to(ROOT)} includes {inc}" for p in paths for inc in includes(p)
           if not (inc.startswith("hitscan/") or inc in bindings_own)]
    assert not bad, "\n".join(bad)


def test_every_public_header_has_a_rule():
    headers = {f"hitscan/{p.name}" for p in (ROOT / "include" / "hitscan").glob("*.hpp")}
    assert headers <= set().union(*PUBLIC_ALLOWED.values()), headers


def test_the_rule_can_fail(tmp_path):
    fake = tmp_path / "geometry_bad.hpp"
    fake.write_text('#include "query/structure.hpp"\n')
    assert [i.split("/")[0] for i in includes(fake)] == ["query"]
    assert "query" not in ALLOWED["geometry"]

"""No function of src_fix/ is longer than 150 lines (tools/function_lengths.py).

The scanner is checked first on a synthetic source whose function lengths are
known (a long one among short ones, braces in comments and strings, a lambda,
a class, an initializer), then run over src_fix/.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO / "tools"))
import function_lengths  # noqa: E402

LIMIT = 150


def test_scanner_on_a_synthetic_source(tmp_path):
    body = "\n".join(f"  x += {k};  // {{ not a brace" for k in range(200))
    source = (
        "namespace {\n"
        "constexpr double TABLE[2] = {1.0, 2.0};\n"
        "}\n"
        "struct S {\n  int f() const { return 1; }\n};\n"
        "template <int D, int NM>\n"
        "void Klass<D, NM>::long_one(int x)\n"
        "{\n"
        '  const char *s = "}}}";\n'
        "  auto lam = [&](int y) {\n    return y;\n  };\n"
        f"{body}\n"
        "}\n"
        "int short_one() { return 0; }\n"
    )
    path = tmp_path / "synthetic.cpp"
    path.write_text(source)
    found = {name: n for name, _, n in function_lengths.functions(path)}
    # the long one: header (2) + "{" + string + lambda (3) + body (200) + "}"
    assert found == {"f": 1, "Klass<D,NM>::long_one": 208, "short_one": 1}


def test_no_function_of_src_fix_over_150_lines():
    run = subprocess.run([sys.executable, str(REPO / "tools" / "function_lengths.py"),
                          "--over", str(LIMIT), str(REPO / "src_fix")],
                         capture_output=True, text=True, timeout=60)
    assert run.returncode == 0, f"functions over {LIMIT} lines:\n{run.stdout}"
    # the scan found the functions: every definition "Class::name(" that starts a
    # line of a source (after its return type), in every .cpp of src_fix/
    total = 0
    for source in sorted((REPO / "src_fix").glob("*.cpp")):
        rows = function_lengths.functions(source)
        found = {name for name, _, _ in rows}
        defined = set(re.findall(r"^[^\s/*#].*?\b(\w+(?:<[^<>()]*>)?::~?\w+)\(",
                                 source.read_text(), re.M))
        assert {d.replace(" ", "") for d in defined} <= found, source.name
        assert max(n for _, _, n in rows) <= LIMIT, source.name
        total += len(defined)
    assert total > 100

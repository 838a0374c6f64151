"""workflow.files's table reader and column writer on synthetic tables (no LAMMPS).

The reader parses plain tables with NumPy and falls back to reading cell by cell
(Python's ``float``) for anything else, so that both give the same doubles and the
errors name the row and the column.
"""

import math

import numpy as np
import pytest

from workflow.files import OutputFormatError, _read_cells, read_table, write_columns_csv


def tricky_values(n=2000, seed=3):
    rng = np.random.default_rng(seed)
    x = rng.standard_normal(n) * 10.0 ** rng.integers(-300, 300, n)
    return np.concatenate([x, [0.1, 1 / 3, -0.0, 5e-324, 1.7976931348623157e308, 2.0 ** 53 + 2,
                               1e16, 123456789012345678.0]])


def test_read_table_synthetic_same_doubles_as_python_float(tmp_path):
    x = tricky_values()
    # %.17g as fix ave/time writes, repr as walls.csv has it, a few other spellings
    cells = [f"{v:.17g}" for v in x[: len(x) // 2]] + [repr(float(v)) for v in x[len(x) // 2:]]
    cells[:4] = ["1E5", "+2.5", "-.5", "7."]
    rows = [cells[i:i + 3] for i in range(0, len(cells) - len(cells) % 3, 3)]
    path = tmp_path / "t.csv"
    path.write_text("# a comment\na,b,c\n" + "\n".join(",".join(r) for r in rows) + "\n")
    table = read_table(path)
    want = np.array([[float(c) for c in r] for r in rows])
    for j, name in enumerate("abc"):
        assert table[name].tobytes() == want[:, j].tobytes()
    # and it was NumPy's reader that read them, not the cell-by-cell fallback
    fast = _read_cells(path.read_text().splitlines(keepends=True)[2:], 3)
    assert fast is not None and fast.tobytes() == want.tobytes()
    assert len(table["a"]) == len(rows) > 600


@pytest.mark.parametrize("text, want", [
    ("a,b,c\n,1,\n2,,3\n", [[math.nan, 1, math.nan], [2, math.nan, 3]]),
    ("a,b\r\n1,2\r\n\r\n3,4\r\n", [[1, 2], [3, 4]]),               # CRLF, a blank line
    ("a , b\n 1 , 2\n3,  \n", [[1, 2], [3, math.nan]]),          # spaces: the checked reader
    ('a,b\n"1",2\n', [[1, 2]]),                                    # quotes: the checked reader
    ("a,b,c\n,,\n", [[math.nan] * 3]),
    ("a,b\n", np.empty((0, 2))),
])
def test_read_table_synthetic_empty_cells_and_spellings(tmp_path, text, want):
    path = tmp_path / "t.csv"
    path.write_bytes(text.encode())
    table = read_table(path)
    got = np.column_stack([table[k] for k in table]) if len(table["a"]) else np.empty((0, 2))
    assert list(table) == [h.strip() for h in text.splitlines()[0].split(",")]
    np.testing.assert_array_equal(got, np.array(want, dtype=float))


@pytest.mark.parametrize("text, named", [
    ("a,b\n1,2\n3,x\n", ["row 3", "column b", "'x'"]),
    ("a,b\n1,2\n3\n", ["a row has not 2 cells"]),
    ("a,b\n1,2,3\n", ["a row has not 2 cells"]),
    ("", ["empty file"]),
])
def test_read_table_synthetic_errors_name_row_and_column(tmp_path, text, named):
    path = tmp_path / "t.csv"
    path.write_text(text)
    with pytest.raises(OutputFormatError) as err:
        read_table(path)
    assert all(w in str(err.value) for w in [str(path)] + named), err.value


def test_write_columns_csv_synthetic_roundtrip_and_text(tmp_path):
    x = tricky_values(300)
    cols = {"step": np.arange(len(x), dtype=float) * 2, "v": x,
            "gap": np.where(np.arange(len(x)) % 7 == 0, np.nan, x),
            "hits": np.where(np.arange(len(x)) == 5, np.nan, np.arange(len(x)) * 3.0)}
    path = write_columns_csv(tmp_path / "w.csv", cols, integer={"step", "hits"})
    lines = path.read_text().splitlines()
    assert lines[0] == "step,v,gap,hits"
    for i in (0, 5, 7, len(x) - 1):
        cells = lines[i + 1].split(",")
        assert cells[0] == str(2 * i) and cells[1] == repr(float(x[i]))
        assert cells[2] == ("" if i % 7 == 0 else repr(float(x[i])))
        assert cells[3] == ("" if i == 5 else str(3 * i))
    back = read_table(path)
    for name, col in cols.items():
        np.testing.assert_array_equal(back[name], col)
        assert back[name].tobytes() == col.tobytes() or np.isnan(col).any()

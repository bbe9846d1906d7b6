"""The one CSV reader (tracking.io.table): the np.loadtxt fast path and the checking reader
give identical arrays, and every defect the fast path would hide or miss is refused by
the checking reader naming file, line and field."""
import numpy as np
import pytest

from tracking.io.table import TornRecordingWarning, _read_checked, read_table, write_table

COLS = ("seq", "t", "a", "b")


@pytest.fixture
def clean(tmp_path):
    rng = np.random.default_rng(3)
    table = np.column_stack([np.arange(50), np.arange(50) / 100.0, rng.normal(size=(50, 2)) * 1e3])
    table[7, 2] = 1e-300  # extreme values survive both paths exactly
    table[8, 3] = -np.pi
    path = tmp_path / "x.csv"
    write_table(path, COLS + ("extra",), np.column_stack([table, np.zeros(50)]))
    return path, table


def test_fast_path_equals_the_checking_reader_bit_for_bit(clean):
    path, table = clean
    fast = read_table(path, COLS, integer=("seq",))
    text = path.read_text()
    checked = _read_checked(path, text[text.index("\n") + 1:], text[:text.index("\n")].split(","),
                            COLS, (), ("seq",), ())
    assert fast.keys() == checked.keys() == set(COLS)
    for k, j in zip(COLS, range(4)):
        assert fast[k].dtype == np.float64 and fast[k].tobytes() == checked[k].tobytes() == table[:, j].tobytes()


@pytest.mark.parametrize("edit, message", [
    (lambda ls: ls[:4] + [""] + ls[4:], r"x\.csv:5: expected 5 fields"),  # loadtxt would skip a blank line
    (lambda ls: ls[:6] + [ls[6] + ",9"] + ls[7:], r"x\.csv:7: expected 5 fields"),
    (lambda ls: ls[:3] + [ls[3].replace(ls[3].split(",")[2], "", 1)] + ls[4:],
     r"x\.csv:4: field 'a': expected a number, got an empty field"),
    (lambda ls: ls[:9] + ["8.5," + ls[9].split(",", 1)[1]] + ls[10:], r"x\.csv:10: field 'seq': expected an integer, got '8\.5'"),
    (lambda ls: ls[:12] + [ls[3]] + ls[13:], r"x\.csv:13: field 'seq': expected a sample number above 10, got 2"),
])
def test_defects_are_named_by_the_checking_reader(clean, edit, message):
    path, _ = clean
    lines = path.read_text().split("\n")[:-1]
    path.write_text("\n".join(edit(lines)) + "\n")
    with pytest.raises(ValueError, match=message):
        read_table(path, COLS, integer=("seq",))


def test_optional_empty_fields_and_text_columns(tmp_path):
    path = tmp_path / "y.csv"
    path.write_text("t,status,v\n0.5,ok,\n1.0,lost,2.5\n")
    cols = read_table(path, ("t",), optional=("v",), text=("status",))
    assert cols["t"].tolist() == [0.5, 1.0] and cols["status"].tolist() == ["ok", "lost"]
    assert np.isnan(cols["v"][0]) and cols["v"][1] == 2.5 and cols["v__empty"].tolist() == [True, False]


def test_a_torn_last_line_is_dropped_or_refused(clean):
    path, table = clean
    path.write_text(path.read_text()[:-7])
    with pytest.warns(TornRecordingWarning, match=r"x\.csv:51: last line is incomplete"):
        cols = read_table(path, COLS)
    assert cols["a"].tobytes() == table[:49, 2].tobytes()
    with pytest.raises(ValueError, match=r"x\.csv:51: last line has no final newline"):
        read_table(path, COLS, torn="raise")


def test_blocks_join_to_the_whole_file_and_defects_keep_their_line_numbers(clean, monkeypatch):
    import tracking.io.table as table_module

    path, table = clean
    whole = read_table(path, COLS, integer=("seq",))
    monkeypatch.setattr(table_module, "BLOCK_BYTES", 97)  # a few lines a block, cut mid-line
    opened = table_module.TableFile(path, COLS, integer=("seq",))
    blocks = list(opened.blocks())
    assert opened.rows == 50 and len(blocks) > 10
    assert [first for first, _ in blocks] == [2 + sum(len(c["seq"]) for _, c in blocks[:k]) for k in range(len(blocks))]
    joined = read_table(path, COLS, integer=("seq",))
    for k in COLS:
        assert joined[k].tobytes() == whole[k].tobytes() == np.concatenate([c[k] for _, c in blocks]).tobytes()
    lines = path.read_text().split("\n")[:-1]
    first_of_third = blocks[2][0] - 1  # index into lines of the third block's first line
    bad = lines[:first_of_third] + [lines[first_of_third - 2]] + lines[first_of_third + 1:]
    path.write_text("\n".join(bad) + "\n")  # a repeated seq on a block's first line
    given = []
    with pytest.raises(ValueError, match=rf"x\.csv:{first_of_third + 1}: field 'seq': expected a sample number above"):
        for _, cols in table_module.TableFile(path, COLS, integer=("seq",)).blocks():
            given.append(cols)
    assert sum(len(c["seq"]) for c in given) == first_of_third - 1  # the lines before it were given
    lines[40] = lines[40].replace(lines[40].split(",")[3], "x", 1)
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(ValueError, match=r"x\.csv:41: field 'b': expected a number, got 'x'"):
        read_table(path, COLS, integer=("seq",))


def test_crlf_line_ends_read_as_lf(tmp_path):
    path = tmp_path / "w.csv"
    path.write_bytes(b"t,status,v\r\n0.5,ok,\r\n1.0,lost,2.5\r\n")  # what the csv module writes
    cols = read_table(path, ("t",), optional=("v",), text=("status",))
    assert cols["t"].tolist() == [0.5, 1.0] and cols["status"].tolist() == ["ok", "lost"] and cols["v"][1] == 2.5


def test_text_columns_and_empty_masks_join_across_blocks_and_own_their_memory(tmp_path, monkeypatch):
    import tracking.io.table as table_module

    rows = [f"{i / 10:.1f},{'ok' if i % 3 else 'degraded'},{'' if i % 4 == 0 else i * 0.5}" for i in range(60)]
    path = tmp_path / "z.csv"
    path.write_text("t,status,v\n" + "\n".join(rows) + "\n")
    whole = read_table(path, ("t",), optional=("v",), text=("status",))
    monkeypatch.setattr(table_module, "BLOCK_BYTES", 53)  # a few lines a block
    joined = read_table(path, ("t",), optional=("v",), text=("status",))
    for k in ("t", "v__empty", "status"):
        assert joined[k].tolist() == whole[k].tolist()
    assert np.array_equal(joined["v"], whole["v"], equal_nan=True)
    assert joined["status"].tolist() == ["ok" if i % 3 else "degraded" for i in range(60)]
    assert joined["v__empty"].tolist() == [i % 4 == 0 for i in range(60)]
    # a block's text column is its own array, not a view keeping the block's every field alive
    cols = _read_checked(path, "".join(r + "\n" for r in rows), ["t", "status", "v"], ("t",), ("v",), (),
                         ("status",))
    assert cols["status"].base is None

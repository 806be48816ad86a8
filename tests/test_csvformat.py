"""Load recordings: malformed files give one clear line naming the file and line number."""

import pytest

from bridge.core.errors import CsvFormatError
from bridge.protocols.csv_formats import read_load_csv

HEADER = "t,L0,L1,L2,L3,L4,L5,L6,L7\n"
ROW = ",1,2,3,4,5,6,7,8\n"


def write(tmp_path, text):
    p = tmp_path / "in.csv"
    p.write_text(text)
    return p


def test_extra_columns_and_any_order_are_fine(tmp_path):
    p = write(tmp_path, "note,L7,L6,L5,L4,L3,L2,L1,L0,t\nx,8,7,6,5,4,3,2,1,0.5\n")
    (row,) = read_load_csv(p)
    assert row.t_s == 0.5 and row.loads_kg == (1, 2, 3, 4, 5, 6, 7, 8)


AFTER = "9" + ROW        # a good row after the bad one: the bad one is not a cut end


@pytest.mark.parametrize(("text", "where", "words"), [
    ("t,L0,L1,L2,L3,L4,L5,L6\n0,1,2,3,4,5,6,7\n", ":1:", "missing column 'L7'"),
    (HEADER + "0" + ROW + "0.01,1,2,x,4,5,6,7,8\n" + AFTER, ":3:", "L2 is 'x', not a number"),
    (HEADER + "0" + ROW + "0.01,1,2,nan,4,5,6,7,8\n" + AFTER, ":3:", "not a finite number"),
    (HEADER + "0" + ROW + "0.02" + ROW + "0.01" + ROW + AFTER, ":4:",
     "time 0.01 s does not increase"),
    (HEADER + "0" + ROW + "0.01,1,2\n" + AFTER, ":3:", "has 3 fields"),
    ("", "", "the file is empty"),
])
def test_malformed_rows_name_the_line(tmp_path, text, where, words):
    p = write(tmp_path, text)
    with pytest.raises(CsvFormatError) as e:
        list(read_load_csv(p))
    msg = str(e.value)
    assert msg.startswith(f"{p}{where}") and words in msg and "\n" not in msg


def test_blank_lines_are_skipped_and_line_numbers_stay_true(tmp_path):
    p = write(tmp_path, HEADER + "0" + ROW + "\n" + "0.01,1,2,3,4,5,6,7,oops\n" + AFTER)
    with pytest.raises(CsvFormatError, match=r"in\.csv:4: L7"):
        list(read_load_csv(p))


def test_a_recording_cut_in_its_last_row_replays_up_to_it_with_one_warning(tmp_path, caplog):
    """Issue 18: a crash or a pulled cable leaves a half-written last row; the rows before it
    are the recording, so they are read, and the cut is said once."""
    rows = "".join(f"{k / 100:.2f}" + ROW for k in range(50))
    for cut in ("0.50,1,2,3", "0.50,1,2,3,4,5,6,7,8e", "0.5"):
        p = write(tmp_path, HEADER + rows + cut)          # no newline: it stopped there
        caplog.clear()
        got = list(read_load_csv(p))
        assert len(got) == 50 and got[-1].t_s == 0.49
        warned = [r for r in caplog.records if "the last row is cut short" in r.getMessage()]
        assert len(warned) == 1 and ":52:" in warned[0].getMessage(), cut

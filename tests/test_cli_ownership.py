"""flexred reproduce and flexred compare never replace a file they did not write.

Before this check, ``reproduce --outdir`` replaced a user's file named like its figure and
``compare --csv`` a user's CSV, silently, with exit status 0. Now such a file is refused before any
work (status 2, the file untouched); a file flexred wrote (recorded with its SHA-256 in
``.flexred-written.json`` beside it) is replaced on a rerun, unless it was edited since.
"""

from __future__ import annotations

import pytest

from flexred.reduction.cli import main
from flexred.output import RECORD_NAME, check_may_replace, record_written, written_by_flexred
from flexred.errors import FlexredValueError
from flexred.reduction.studies.example1 import FIGURE_NAME


def test_reproduce_refuses_to_replace_a_users_file_and_replaces_its_own(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    mine = out / FIGURE_NAME
    mine.write_text("a user's notes", encoding="utf-8")
    assert main(["reproduce", "example1", "--outdir", str(out)]) == 2
    assert mine.read_text(encoding="utf-8") == "a user's notes"
    assert "was not written by flexred" in capsys.readouterr().err
    mine.unlink()
    assert main(["reproduce", "example1", "--outdir", str(out)]) == 0
    assert written_by_flexred(mine) and (out / RECORD_NAME).exists()
    assert main(["reproduce", "example1", "--outdir", str(out)]) == 0  # its own figure: replaced


def test_reproduce_json_and_compare_csv_refuse_foreign_files(tmp_path, capsys):
    users = tmp_path / "results.json"
    users.write_text("{}", encoding="utf-8")
    assert main(["reproduce", "example1", "--outdir", str(tmp_path / "o"), "--json", str(users)]) == 2
    csv = tmp_path / "table.csv"
    csv.write_text("mine\n", encoding="utf-8")
    assert main(["compare", "--examples", "example1", "--orders", "2", "--csv", str(csv), "--no-png", "--quiet"]) == 2
    assert users.read_text(encoding="utf-8") == "{}" and csv.read_text(encoding="utf-8") == "mine\n"
    capsys.readouterr()


def test_compare_replaces_its_own_csv_but_not_once_edited(tmp_path, capsys):
    csv = tmp_path / "table.csv"
    args = ["compare", "--examples", "example1", "--orders", "2", "--csv", str(csv), "--no-png", "--quiet"]
    assert main(args) == 0 and written_by_flexred(csv)
    assert main(args) == 0
    csv.write_text(csv.read_text(encoding="utf-8") + "# edited\n", encoding="utf-8")
    assert main(args) == 2
    assert csv.read_text(encoding="utf-8").endswith("# edited\n")
    capsys.readouterr()


def test_record_is_per_file_and_content(tmp_path):
    a, b = tmp_path / "a.txt", tmp_path / "b.txt"
    a.write_text("1"), b.write_text("2")
    record_written(a)
    assert written_by_flexred(a) and not written_by_flexred(b)
    check_may_replace(a, "--x")
    check_may_replace(tmp_path / "new.txt", "--x")  # a new file is always fine
    with pytest.raises(FlexredValueError, match=r"--x .*b\.txt.* not written by flexred"):
        check_may_replace(b, "--x")
    (tmp_path / RECORD_NAME).write_text("not json")
    assert not written_by_flexred(a)  # a damaged record trusts nothing

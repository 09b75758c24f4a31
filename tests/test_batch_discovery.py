"""Tests of nldob.batch.discovery: which logs an input names, and their output names."""

from __future__ import annotations

import pytest

pytest.importorskip("distributed", reason="nldob.batch needs the batch extra (dask[distributed])")

from nldob.batch.discovery import discover, output_name
from nldob.exceptions import InvalidParameterError


def _tree(root):
    """site1/robotA/run3.csv, a bare .db3, a ROS 2 bag folder (with its storage file), a hidden folder, a README."""
    (root / "site1" / "robotA").mkdir(parents=True)
    (root / "site1" / "robotA" / "run3.csv").write_text("t\n")
    (root / "site1" / "short.db3").write_text("")
    bag = root / "site2" / "bag1"
    bag.mkdir(parents=True)
    (bag / "metadata.yaml").write_text("")
    (bag / "bag1_0.db3").write_text("")
    (root / ".cache").mkdir()
    (root / ".cache" / "old.csv").write_text("t\n")
    (root / "README.md").write_text("")
    return root


def _names(logs):
    return [log.name for log in logs]


def test_directory_names_are_relative_paths_with_double_underscores(tmp_path):
    """A directory is searched recursively; names are relative paths with / -> __; bag folders are one log."""
    root = _tree(tmp_path / "logs")
    logs = discover([root])
    assert _names(logs) == ["site1__robotA__run3.csv", "site1__short.db3", "site2__bag1"]
    assert logs[2].path == root / "site2" / "bag1"
    assert output_name(root.relative_to(tmp_path) / "a" / "b.npz") == "logs__a__b.npz"


def test_files_and_patterns(tmp_path, monkeypatch):
    """A file is named by its file name; a pattern's matches relative to its directory before the wildcard."""
    root = _tree(tmp_path / "logs")
    assert _names(discover([root / "site1" / "robotA" / "run3.csv"])) == ["run3.csv"]
    assert _names(discover([root / "site2" / "bag1"])) == ["bag1"]
    assert _names(discover([f"{root}/**/*.csv"])) == ["site1__robotA__run3.csv"]
    assert _names(discover([f"{root}/site*"])) == ["site1__robotA__run3.csv", "site1__short.db3", "site2__bag1"]
    monkeypatch.chdir(root)
    assert _names(discover(["site1/*/*.csv"])) == ["robotA__run3.csv"]
    assert _names(discover(["*"])) == ["site1__robotA__run3.csv", "site1__short.db3", "site2__bag1"]


def test_the_same_log_twice_is_one_log_and_the_output_directory_is_skipped(tmp_path):
    """A log reached from two inputs is taken once; the output directory inside an input is not searched."""
    root = _tree(tmp_path / "logs")
    (root / "out" / "estimates").mkdir(parents=True)
    (root / "out" / "summary.csv").write_text("log\n")
    logs = discover([root, root / "site1" / "robotA" / "run3.csv"], exclude=root / "out")
    assert _names(logs) == ["site1__robotA__run3.csv", "site1__short.db3", "site2__bag1"]


@pytest.mark.parametrize(
    "inputs, message",
    [
        (lambda r: [r / "missing.csv"], "no such log"),
        (lambda r: [f"{r}/nothing*.csv"], "no log in"),
        (lambda r: [r / "README.md"], "is not a log"),
        (lambda r: [r / ".cache" / ".."], None),  # fine: the root again
        (
            lambda r: [r / "site1" / "robotA" / "run3.csv", r / "again" / "run3.csv"],
            "would both be written as run3.csv",
        ),
    ],
)
def test_bad_inputs(tmp_path, inputs, message):
    """Missing inputs, patterns or directories without logs, non-log files and clashing names are errors."""
    root = _tree(tmp_path / "logs")
    (root / "again").mkdir()
    (root / "again" / "run3.csv").write_text("t\n")
    if message is None:
        assert discover(inputs(root))
        return
    with pytest.raises(InvalidParameterError, match=message):
        discover(inputs(root))


def test_empty_directory_is_an_error(tmp_path):
    """A directory with no log in it says what was looked for."""
    (tmp_path / "empty").mkdir()
    with pytest.raises(InvalidParameterError, match=r"\.csv, \.npz, \.bag, \.db3, \.mcap"):
        discover([tmp_path / "empty"])


@pytest.mark.parametrize("pattern", [False, True])
def test_a_symlink_loop_is_searched_once(tmp_path, pattern):
    """A link back up the tree (``a/loop -> ..``) adds no log: each is named by its one real path.

    Before, the search followed the loop 40 levels deep and named a log through every level, until
    "File name too long"; a ``**`` pattern followed it too.
    """
    root = _tree(tmp_path / "logs")
    (root / "site1" / "robotA" / "loop").symlink_to("..", target_is_directory=True)
    (root / "site1" / "up").symlink_to(root, target_is_directory=True)
    logs = discover([f"{root}/**/*.csv" if pattern else root])
    expected = (
        ["site1__robotA__run3.csv"] if pattern else ["site1__robotA__run3.csv", "site1__short.db3", "site2__bag1"]
    )
    assert _names(logs) == expected
    assert all(len(log.path.relative_to(root).parts) <= 3 for log in logs)


def test_a_folder_linked_twice_is_searched_once(tmp_path):
    """Two links to one folder: its logs are taken once, by the first path that reaches them (sorted order)."""
    root = _tree(tmp_path / "logs")
    (root / "zz_same").symlink_to(root / "site1", target_is_directory=True)
    assert _names(discover([root])) == ["site1__robotA__run3.csv", "site1__short.db3", "site2__bag1"]


def test_a_name_clash_within_one_input_advises_renaming(tmp_path):
    """``a/b.csv`` and ``a__b.csv`` under the one input clash: the advice is to rename (their parent was given).

    Logs from two inputs that clash are still told to give their common parent, which is then true advice.
    """
    root = tmp_path / "logs"
    (root / "a").mkdir(parents=True)
    (root / "a" / "b.csv").write_text("t\n")
    (root / "a__b.csv").write_text("t\n")
    with pytest.raises(InvalidParameterError, match=r"would both be written as a__b\.csv; rename one of them") as info:
        discover([root])
    assert "common parent" not in str(info.value)
    (tmp_path / "x").mkdir()
    (tmp_path / "x" / "b.csv").write_text("t\n")
    with pytest.raises(InvalidParameterError, match="give their common parent directory"):
        discover([root / "a" / "b.csv", tmp_path / "x" / "b.csv"])

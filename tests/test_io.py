"""tacman_drake.io: a file is replaced whole or not at all."""

import pytest

from tacman_drake.io import atomic_output, write_text_atomic


def test_replaces_whole(tmp_path):
    path = tmp_path / "sub" / "out.txt"
    write_text_atomic(path, "one")
    write_text_atomic(path, "two")
    assert path.read_text() == "two"
    assert sorted(p.name for p in path.parent.iterdir()) == ["out.txt"]


def test_failed_writer_keeps_the_old_file_and_leaves_no_temporary(tmp_path):
    path = tmp_path / "out.txt"
    write_text_atomic(path, "good")
    with pytest.raises(RuntimeError):
        with atomic_output(path) as tmp:
            tmp.write_text("half")
            raise RuntimeError("interrupted")
    assert path.read_text() == "good"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.txt"]


def test_permissions_follow_the_umask(tmp_path):
    path = write_text_atomic(tmp_path / "out.txt", "x")
    assert path.stat().st_mode & 0o644 == 0o644


def test_a_directory_as_the_output_is_named_and_leaves_no_temporary(tmp_path):
    from tacman_drake.io import check_output_path, write_text_atomic

    d = tmp_path / "results.md"
    d.mkdir()
    with pytest.raises(IsADirectoryError) as e:
        write_text_atomic(d, "x")
    assert e.value.filename == str(d)
    assert [p.name for p in tmp_path.iterdir()] == ["results.md"]  # no .results.md.*.tmp left
    f = tmp_path / "plain"
    f.write_text("")
    with pytest.raises(NotADirectoryError) as e:
        check_output_path(f / "deeper" / "x.json")
    assert e.value.filename == str(f)
    assert check_output_path(tmp_path / "new" / "x.json") == tmp_path / "new" / "x.json"
    assert not (tmp_path / "new").exists()  # checking creates nothing


def test_a_dangling_symbolic_link_on_the_way_is_named(tmp_path):
    from tacman_drake.io import check_output_path

    (tmp_path / "gone").symlink_to(tmp_path / "nowhere")
    with pytest.raises(FileNotFoundError) as e:
        check_output_path(tmp_path / "gone" / "x.md")
    assert e.value.filename == str(tmp_path / "gone")


def test_output_path_problem_names_the_first_bad_path(tmp_path):
    from tacman_drake.io import output_path_problem

    d = tmp_path / "adir"
    d.mkdir()
    assert output_path_problem(None, tmp_path / "ok.json") is None
    assert output_path_problem(tmp_path / "ok.json", None, d) == f"{d}: Is a directory"

"""Atomic text files: the target is the old file or the complete new one, never a torn one."""
import os
import threading

import pytest

from stridemap.util.atomic import AtomicTextFile, atomic_text_writer, partial_path


def test_commit_replaces_and_leaves_no_debris(tmp_path):
    target = tmp_path / "out.csv"
    target.write_text("old\n")
    with atomic_text_writer(target) as f:
        f.write("new,")
        f.flush()
        assert target.read_text() == "old\n"          # nothing visible before the end of the block
        f.write("complete\n")
    assert target.read_text() == "new,complete\n"
    assert os.listdir(tmp_path) == ["out.csv"]


@pytest.mark.parametrize("exc", [RuntimeError, KeyboardInterrupt])
def test_exception_keeps_old_file(tmp_path, exc):
    target = tmp_path / "out.csv"
    target.write_text("old\n")
    with pytest.raises(exc):
        with atomic_text_writer(target) as f:
            f.write("half a row,")
            raise exc()
    assert target.read_text() == "old\n" and os.listdir(tmp_path) == ["out.csv"]


def test_new_file_gets_umask_mode_and_existing_mode_is_kept(tmp_path):
    old = os.umask(0o027)
    try:
        with atomic_text_writer(tmp_path / "new.txt") as f:
            f.write("x")
    finally:
        os.umask(old)
    assert os.stat(tmp_path / "new.txt").st_mode & 0o777 == 0o640   # not mkstemp's 0o600
    shared = tmp_path / "shared.txt"
    shared.write_text("a")
    os.chmod(shared, 0o664)
    with atomic_text_writer(shared) as f:
        f.write("b")
    assert os.stat(shared).st_mode & 0o777 == 0o664


def test_unwritable_places_raise_oserror_at_open(tmp_path):
    with pytest.raises(IsADirectoryError):
        AtomicTextFile(tmp_path)
    with pytest.raises(FileNotFoundError):
        AtomicTextFile(tmp_path / "missing" / "x.csv")


def test_discard_and_commit_are_idempotent(tmp_path):
    f = AtomicTextFile(tmp_path / "x.csv")
    f.write("a")
    f.discard()
    f.commit()                                         # closed: does nothing
    assert os.listdir(tmp_path) == []


def test_partial_path():
    assert str(partial_path("/d/family.csv")) == "/d/family.partial.csv"
    assert str(partial_path("out")) == "out.partial"


def test_threads_writing_one_target_each_publish_a_whole_file(tmp_path):
    target = tmp_path / "t.txt"
    texts = [f"{i}\n" * 2000 for i in range(8)]

    def work(t):
        with atomic_text_writer(target) as f:
            f.write(t)

    threads = [threading.Thread(target=work, args=(t,)) for t in texts]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    assert target.read_text() in texts and os.listdir(tmp_path) == ["t.txt"]

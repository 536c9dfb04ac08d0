"""Atomic text files: the target is the old file or the complete new one, never a torn one."""
import os
import stat
import threading
from pathlib import Path

import pytest

from stridemap.util.atomic import AtomicTextFile, atomic_text_writer, destination, partial_path, write_atomic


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


def test_a_symlink_stays_a_link_and_its_target_is_replaced(tmp_path):
    real = tmp_path / "real.csv"
    real.write_text("old\n")
    link = tmp_path / "link.csv"
    link.symlink_to("real.csv")
    chain = tmp_path / "chain.csv"
    chain.symlink_to(link)
    with atomic_text_writer(chain) as f:
        f.write("new\n")
    assert chain.is_symlink() and link.is_symlink()
    assert real.read_text() == "new\n" and not real.is_symlink()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["chain.csv", "link.csv", "real.csv"]
    write_atomic(link, b"bytes\n")
    assert link.is_symlink() and real.read_bytes() == b"bytes\n"


def test_a_failed_write_through_a_symlink_leaves_the_target(tmp_path):
    real = tmp_path / "real.csv"
    real.write_text("old\n")
    (tmp_path / "link.csv").symlink_to(real)
    with pytest.raises(RuntimeError):
        with atomic_text_writer(tmp_path / "link.csv") as f:
            f.write("torn")
            raise RuntimeError("failed")
    assert real.read_text() == "old\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["link.csv", "real.csv"]


def test_a_dangling_symlink_creates_the_file_it_names(tmp_path):
    (tmp_path / "link.csv").symlink_to("sub/new.csv")
    (tmp_path / "sub").mkdir()
    with atomic_text_writer(tmp_path / "link.csv") as f:
        f.write("x\n")
    assert (tmp_path / "link.csv").is_symlink()
    assert (tmp_path / "sub" / "new.csv").read_text() == "x\n"


def _read_fifo(path, out):
    with open(path) as fh:
        out.append(fh.read())


@pytest.mark.parametrize("how", ["writer", "write_atomic"])
def test_a_fifo_is_written_in_place_never_replaced(tmp_path, how):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    got = []
    reader = threading.Thread(target=_read_fifo, args=(fifo, got))
    reader.start()
    if how == "writer":
        with atomic_text_writer(fifo) as f:
            f.write("a,b\n1,2\n")
    else:
        write_atomic(fifo, "a,b\n1,2\n")
    reader.join(timeout=60)
    assert got == ["a,b\n1,2\n"]
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["pipe"]


def test_destination_of_a_device_is_direct_and_of_a_directory_refused(tmp_path):
    assert destination(os.devnull) == (Path(os.devnull), True)
    assert destination(tmp_path / "new.csv") == (tmp_path / "new.csv", False)
    (tmp_path / "d").mkdir()
    (tmp_path / "dlink").symlink_to("d")
    for p in (tmp_path / "d", tmp_path / "dlink"):
        with pytest.raises(IsADirectoryError):
            destination(p)
        with pytest.raises(IsADirectoryError):
            atomic_text_writer(p).__enter__()

"""Output files kept safe: the family CSV through a symbolic link and into a FIFO (never replaced)."""
import os
import stat
import threading

from stridemap.cli.app import main

FAMILY = ["family", "scout2", "--apex-height", "0.35", "--speed", "1", "--pitch-rate-deg-max", "150"]


def test_family_csv_through_a_symlink_replaces_the_target_and_keeps_the_link(tmp_path, capsys):
    real = tmp_path / "real.csv"
    real.write_text("old\n")
    link = tmp_path / "link.csv"
    link.symlink_to("real.csv")
    assert main([*FAMILY, "--csv", str(link)]) == 0
    capsys.readouterr()
    assert link.is_symlink() and os.readlink(link) == "real.csv"
    rows = real.read_text().splitlines()
    assert rows[0].startswith("y,theta,xdot,thetadot") and len(rows) > 2
    assert sorted(p.name for p in tmp_path.iterdir()) == ["link.csv", "real.csv"]


def test_family_csv_into_a_fifo_is_written_in_place(tmp_path, capsys):
    fifo = tmp_path / "rows"
    os.mkfifo(fifo)
    got = []
    reader = threading.Thread(target=lambda: got.append(open(fifo).read()))
    reader.start()
    assert main([*FAMILY, "--csv", str(fifo)]) == 0
    capsys.readouterr()
    reader.join(timeout=120)
    assert got and got[0].startswith("y,theta,xdot,thetadot")
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rows"]

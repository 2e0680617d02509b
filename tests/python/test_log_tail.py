from pathlib import Path

from uavarm.host.log import FlightLogWriter
from uavarm.host.log.tail import LogTail


class Clock:
    t = 0.0

    def __call__(self) -> float:
        return self.t


def test_tail_sees_whole_rows_as_they_are_flushed(tmp_path: Path) -> None:
    clock = Clock()
    w = FlightLogWriter(tmp_path / "f", clock=clock)
    tail = LogTail(tmp_path / "f")
    assert tail.poll().new_rows == {}
    w.event(5, "link_up", "firmware, with a comma")
    w.append("correction", [10, "thesis", 0.1, 0, 0, 0, 0, 0, 2.0, 0.0, "active"])
    assert tail.poll().new_rows == {}  # still buffered by the writer
    w.flush()
    upd = tail.poll()
    assert upd.new_rows == {"events": 1, "correction": 1}
    assert upd.events == (("5", "link_up", "firmware, with a comma"),)
    assert tail.latest("correction") == {
        "t_us": "10", "method": "thesis", "roll_rad": "0.1", "pitch_rad": "0.0",
        "yaw_rad": "0.0", "offset_w_m_x": "0.0", "offset_w_m_y": "0.0", "offset_w_m_z": "0.0",
        "mass_kg": "2.0", "thrust_n": "0.0",
        "status": "active",
    }  # fmt: skip
    # A row still being written (no newline yet) waits for its end.
    with (tmp_path / "f" / "correction.csv").open("a") as fh:
        fh.write("20,thesis,0.2,0,0,0,0")
    assert tail.poll().new_rows == {}
    with (tmp_path / "f" / "correction.csv").open("a") as fh:
        fh.write(",0,2.0,0.0,active\n")
    assert tail.poll().new_rows == {"correction": 1}
    assert tail.latest("correction")["roll_rad"] == "0.2"  # type: ignore[index]
    assert tail.rows("correction") == 2
    w.close()


def test_a_row_with_text_where_numbers_belong_is_counted_not_shown(tmp_path: Path) -> None:
    w = FlightLogWriter(tmp_path / "f", clock=Clock())
    tail = LogTail(tmp_path / "f")
    w.append("correction", [10, "thesis", 0.1, 0, 0, 0, 0, 0, 2.0, 0.0, "active"])
    w.flush()
    tail.poll()
    with (tmp_path / "f" / "correction.csv").open("a") as fh:
        fh.write("20,thesis,lots,0,0,0,0,0,2.0,0.0,active\n")  # right width, not a number
    assert tail.poll().new_rows == {}
    assert tail.latest("correction")["roll_rad"] == "0.1"  # type: ignore[index]
    w.close()

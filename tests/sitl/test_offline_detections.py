"""sitl.offline.detections: the table records whether a row's lines are in the undistorted image."""

from __future__ import annotations

import pyarrow as pa

from sitl.offline.detections import DETECTION_COLUMNS, detection_row, detections_table
from vision.types import Detection, Line, Sideline, Status


def test_rows_say_whether_their_lines_are_undistorted() -> None:
    line = Line.canonical(300.0, 0.2)
    rows = [detection_row(Detection(i, Status.TRACKING, 0.9, left=Sideline(line), undistorted=und), i, i / 15)
            for i, und in enumerate((True, False))]
    assert [r["undistorted"] for r in rows] == [True, False]
    table = detections_table(rows)
    assert table.column_names == list(DETECTION_COLUMNS) and DETECTION_COLUMNS[-1] == "undistorted"
    assert table.schema.field("undistorted").type == pa.bool_()
    assert table.column("undistorted").to_pylist() == [True, False]
    assert table.column("left_r_px").to_pylist() == [line.r, line.r]

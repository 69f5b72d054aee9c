"""Vendors the runway tables into the package (sitl/resources/data/).

    python tools/vendor_runway_data.py SRC_DIR

SRC_DIR holds ``ourairports-runways.csv`` (OurAirports, public domain) and ``lard-runways.json``
(+ ``lard-runways.LICENSE``, MIT). The OurAirports table is written as Parquet sorted by airport,
in small row groups with statistics on ``airport_ident``, so one airport's lookup reads one row
group instead of parsing 15,000 rows; every column is kept as text, exactly as published.
"""

from __future__ import annotations

import gzip
import shutil
import sys
from pathlib import Path

import pyarrow as pa
import pyarrow.csv as pacsv
import pyarrow.parquet as pq

OUT = Path(__file__).resolve().parents[1] / "sitl" / "resources" / "data"
ROW_GROUP = 256


def main(src: Path) -> None:
    csv_path = src / "ourairports-runways.csv"
    names = pacsv.read_csv(csv_path, read_options=pacsv.ReadOptions(block_size=1 << 24)).column_names
    table = pacsv.read_csv(csv_path, convert_options=pacsv.ConvertOptions(
        column_types={n: pa.string() for n in names}, strings_can_be_null=False))
    table = table.sort_by([("airport_ident", "ascending")])
    OUT.mkdir(parents=True, exist_ok=True)
    pq.write_table(table, OUT / "ourairports-runways.parquet", compression="zstd", compression_level=19,
                   row_group_size=ROW_GROUP, write_statistics=["airport_ident"], use_dictionary=True)
    with (src / "lard-runways.json").open("rb") as fh, gzip.GzipFile(OUT / "lard-runways.json.gz", "wb",
                                                                       mtime=0) as out:
        shutil.copyfileobj(fh, out)
    shutil.copyfile(src / "lard-runways.LICENSE", OUT / "lard-runways.LICENSE")
    print(f"{table.num_rows} runways -> {OUT}")


if __name__ == "__main__":
    main(Path(sys.argv[1] if len(sys.argv) > 1 else "../shared/data"))

"""Per-curve study results as a Parquet file (pyarrow): one column per quantity, vectors as
fixed-size lists, so that other tools (pandas, polars, DuckDB) read them directly."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def write_columns(path: Path, columns: dict, metadata: dict | None = None) -> None:
    """Write arrays (N,) or (N, k) as a Parquet table; ``metadata`` (str -> str) in its schema."""
    import pyarrow as pa  # lazy: only the study commands need it
    import pyarrow.parquet as pq

    arrays, names = [], []
    for name, values in columns.items():
        values = np.asarray(values)
        if values.ndim == 1:
            arrays.append(pa.array(values))
        elif values.ndim == 2:
            flat = pa.array(np.ascontiguousarray(values).reshape(-1))
            arrays.append(pa.FixedSizeListArray.from_arrays(flat, values.shape[1]))
        else:
            raise ValueError(f"column {name!r} must be 1-D or 2-D, got shape {values.shape}")
        names.append(name)
    table = pa.Table.from_arrays(arrays, names=names)
    if metadata:
        table = table.replace_schema_metadata({str(k): str(v) for k, v in metadata.items()})
    tmp = Path(path).with_name(Path(path).name + ".tmp")
    pq.write_table(table, tmp)
    tmp.replace(path)


def read_columns(path: Path) -> tuple[dict, dict]:
    """(columns, metadata) of a file written by :func:`write_columns`."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pq.read_table(path)
    out = {}
    for name in table.column_names:
        col = table.column(name).combine_chunks()
        if pa.types.is_fixed_size_list(col.type):
            width = col.type.list_size
            out[name] = col.flatten().to_numpy(zero_copy_only=False).reshape(-1, width)
        else:
            out[name] = col.to_numpy(zero_copy_only=False)
    meta = {k.decode(): v.decode() for k, v in (table.schema.metadata or {}).items()}
    return out, meta

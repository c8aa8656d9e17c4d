"""Reading a recording (.rrd) back from the file alone: its entities and a component's
values over time (rerun-sdk's RrdReader)."""
from rerun.chunk import RrdReader


def entities(path):
    """entity path -> list of chunks, from the file alone."""
    out = {}
    for chunk in RrdReader(str(path)).stream().to_chunks():
        out.setdefault(chunk.entity_path, []).append(chunk)
    return out


def column(chunks, component):
    """(times s, values: one list per row) of a component over an entity's chunks, in
    time order."""
    times, values = [], []
    for chunk in chunks:
        batch = chunk.to_record_batch()
        names = batch.schema.names
        if component not in names:
            continue
        if "sim_time" in names:
            times += [v.value / 1e9 for v in batch.column(names.index("sim_time"))]
        else:
            times += [None] * batch.num_rows
        values += batch.column(names.index(component)).to_pylist()
    order = sorted(range(len(times)), key=lambda k: (times[k] is not None, times[k] or 0))
    return [times[k] for k in order], [values[k] for k in order]

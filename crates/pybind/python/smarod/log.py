"""Read smarod's MCAP run logs into numpy arrays (with the `mcap` PyPI package).

Every run of `smarod track` (and of the simulator) writes one MCAP file whose channels carry
JSON messages (`jsonschema` schemas). `read_log` turns each channel into a dict of numpy
arrays, one row per message:

    >>> log = smarod.read_log("heart.mcap")
    >>> tip = log["/tip/estimated"]
    >>> tip["time_s"].shape, tip["position_m"].shape        # (K,), (K, 3)

Nested fields are joined with dots (`pose.position.x`); an optional number missing from some
messages is NaN there, a missing flag is False. Fields whose values do not stack into one rectangular numeric array
(strings, lists of varying length, Foxglove scene entities) are kept as a list with one entry
per message. A file cut short (a run killed
mid-write) is read up to its last complete record.
"""

from __future__ import annotations

import json
import struct
import os
from collections.abc import Iterator
from typing import Any

import numpy as np

__all__ = ["read_log", "read_log_metadata"]


def _records(path: str | os.PathLike[str]) -> Iterator[Any]:
    from mcap.exceptions import McapError
    from mcap.stream_reader import StreamReader

    with open(path, "rb") as f:
        reader = StreamReader(f, skip_magic=False, emit_chunks=False)
        try:
            yield from reader.records
        except (McapError, EOFError, ValueError, struct.error):
            # A cut file: everything up to the last complete record has been read.
            return


def _flatten(prefix: str, value: Any, out: dict[str, Any]) -> None:
    if isinstance(value, dict):
        for k, v in value.items():
            _flatten(f"{prefix}.{k}" if prefix else str(k), v, out)
    else:
        out[prefix] = value


def _stack(values: list[Any]) -> Any:
    """One numpy array if the values are numbers of one shape, else the list itself.

    Missing values (None, an optional field) become NaN when the others are numbers.
    """
    present = [v for v in values if v is not None]
    if present and all(isinstance(v, bool) for v in present):
        # A flag left out of a message (serialised only when set) is false there.
        return np.asarray([bool(v) for v in values], dtype=bool)
    if not present or any(isinstance(v, (str, bool, dict)) for v in present):
        return values
    try:
        sample = np.asarray(present[0], dtype=np.float64)
        filled = [np.full(sample.shape, np.nan) if v is None else v for v in values]
        arr = np.asarray(filled, dtype=np.float64)
    except (ValueError, TypeError):  # ragged, or not numbers
        return values
    if all(isinstance(v, int) for v in present) and len(present) == len(values):
        return arr.astype(np.int64)
    return arr


def read_log(path: str | os.PathLike[str]) -> dict[str, dict[str, Any]]:
    """Every channel of the MCAP file at `path`: {topic: {field: array}}.

    Each channel has `log_time_s` (the record's log time, seconds since the start of the
    run), `time_s` (the message's own field, or the log time when it has none) and one entry
    per message field. Messages that are not JSON are skipped.
    """
    from mcap.records import Channel, Message

    if not os.path.exists(path):
        raise FileNotFoundError(f"no run log at '{path}'")
    channels: dict[int, Channel] = {}
    rows: dict[int, list[dict[str, Any]]] = {}
    times: dict[int, list[int]] = {}
    saw_header = False
    for record in _records(path):
        saw_header = True
        if isinstance(record, Channel):
            channels[record.id] = record
            rows.setdefault(record.id, [])
            times.setdefault(record.id, [])
        elif isinstance(record, Message):
            ch = channels.get(record.channel_id)
            if ch is None or ch.message_encoding != "json":
                continue
            flat: dict[str, Any] = {}
            _flatten("", json.loads(record.data), flat)
            rows[ch.id].append(flat)
            times[ch.id].append(record.log_time)
    if not saw_header:
        raise ValueError(f"'{path}' is not an MCAP file")

    out: dict[str, dict[str, Any]] = {}
    for cid, ch in channels.items():
        msgs = rows[cid]
        log_time_s = np.asarray(times[cid], dtype=np.float64) * 1e-9
        fields: dict[str, Any] = {"log_time_s": log_time_s}
        keys: list[str] = []
        for m in msgs:
            for k in m:
                if k not in fields and k not in keys:
                    keys.append(k)
        for k in keys:
            fields[k] = _stack([m.get(k) for m in msgs])
        fields.setdefault("time_s", log_time_s)
        out[ch.topic] = fields
    return out


def read_log_metadata(path: str | os.PathLike[str]) -> dict[str, dict[str, Any]]:
    """The metadata records of the log ({name: {key: value}}); JSON values are decoded."""
    from mcap.records import Metadata

    out: dict[str, dict[str, Any]] = {}
    for record in _records(path):
        if isinstance(record, Metadata):
            entry: dict[str, Any] = {}
            for k, v in record.metadata.items():
                try:
                    entry[k] = json.loads(v)
                except ValueError:
                    entry[k] = v
            out[record.name] = entry
    return out

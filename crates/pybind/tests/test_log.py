import json

import numpy as np
import pytest
from mcap.writer import Writer

import smarod

TIP_SCHEMA = json.dumps({"type": "object", "properties": {"position_mm": {"type": "array"}}}).encode()


def write_log(path, cycles=50, keep_fraction=1.0):
    with open(path, "wb") as f:
        w = Writer(f, chunk_size=512)
        w.start(profile="", library="test")
        tip = w.register_schema("smarod.Tip", "jsonschema", TIP_SCHEMA)
        load = w.register_schema("smarod.Load", "jsonschema", b"{}")
        ch_tip = w.register_channel("/tip/estimated", "json", tip)
        ch_load = w.register_channel("/load/estimate", "json", load)
        w.add_metadata("run", {"version": "0.1.0", "config": json.dumps({"seed": 7})})
        for k in range(cycles):
            t_ns = k * 20_000_000
            msg = {"position_mm": [k * 1.0, -k * 0.5, 120.0 - k * 0.01], "frame_id": "base"}
            if k % 2:
                msg["error_mm"] = 0.5 * k  # an optional field
            w.add_message(ch_tip, log_time=t_ns, data=json.dumps(msg).encode(), publish_time=t_ns)
            lm = {"time_s": 100.0 + k, "load_g": 0.1 * k, "confident": k > 10, "nested": {"value": k}}
            w.add_message(ch_load, log_time=t_ns, data=json.dumps(lm).encode(), publish_time=t_ns)
        w.finish()
    if keep_fraction < 1.0:
        data = open(path, "rb").read()
        open(path, "wb").write(data[: int(len(data) * keep_fraction)])


def test_read_log_gives_numpy_arrays_per_channel(tmp_path):
    path = tmp_path / "run.mcap"
    write_log(path)
    log = smarod.read_log(path)
    assert set(log) == {"/tip/estimated", "/load/estimate"}
    tip = log["/tip/estimated"]
    assert tip["position_mm"].shape == (50, 3) and tip["position_mm"].dtype == np.float64
    np.testing.assert_allclose(tip["time_s"], np.arange(50) * 0.02)
    np.testing.assert_array_equal(tip["log_time_s"], tip["time_s"])
    assert np.isnan(tip["error_mm"][0::2]).all() and tip["error_mm"][3] == 1.5
    assert tip["position_mm"][10].tolist() == [10.0, -5.0, 119.9]
    assert tip["frame_id"] == ["base"] * 50  # strings stay a list
    load = log["/load/estimate"]
    assert load["confident"].dtype == bool and load["confident"].sum() == 39
    assert load["nested.value"].tolist() == list(range(50))
    assert load["nested.value"].dtype == np.int64
    assert load["time_s"][0] == 100.0  # the message's own time field wins over the log time
    meta = smarod.read_log_metadata(path)
    assert meta["run"]["config"] == {"seed": 7} and meta["run"]["version"] == "0.1.0"


def test_a_cut_log_is_read_up_to_its_last_complete_chunk(tmp_path):
    whole, cut = tmp_path / "whole.mcap", tmp_path / "cut.mcap"
    write_log(whole, cycles=400)
    write_log(cut, cycles=400, keep_fraction=0.5)
    n_whole = len(smarod.read_log(whole)["/tip/estimated"]["log_time_s"])
    n_cut = len(smarod.read_log(cut)["/tip/estimated"]["log_time_s"])
    assert n_whole == 400
    assert 100 < n_cut < 300


def test_missing_or_foreign_files_raise(tmp_path):
    with pytest.raises(FileNotFoundError, match="no run log"):
        smarod.read_log(tmp_path / "absent.mcap")
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not an mcap file at all")
    with pytest.raises(ValueError, match="not an MCAP file"):
        smarod.read_log(junk)

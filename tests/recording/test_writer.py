"""The writer's parts: records byte for byte as ``mcap`` writes them, the chunk policy's bounds, and a
recording that fails without stopping the run."""

from __future__ import annotations

import math
from pathlib import Path

import orjson
import pytest
from mcap.data_stream import RecordBuilder
from mcap.reader import make_reader
from mcap.records import Chunk, Message, MessageIndex
from recrig import DOG, PERIOD_S

from cranifsm.loop.loop import LoopOptions
from cranifsm.loop.tick import TickOutcome
from cranifsm.procedure.io import SPINDLE_OFF, Command, TickInputs
from cranifsm.recording import mcap_file, schemas
from cranifsm.recording.chunk_builder import ChunkBuilder, chunk_record_prefix, message_index_record
from cranifsm.recording.chunking import ChunkPolicy
from cranifsm.recording.reader import load
from cranifsm.recording.schemas import TICK_FIELD_NAMES
from cranifsm.recording.tick_message import record_row, tick_message
from cranifsm.recording.writer import Recorder, encode, log_level
from cranifsm.results.table import STATE_INDEX
from cranifsm.runtime.execute import execute
from cranifsm.runtime.request import RunRequest, prepare
from cranifsm.vocabulary import Stage, State
from safety.codes import FaultCode
from safety.gate import GateMode, GateResult
from safety.monitor import CLEAR

pytestmark = pytest.mark.timeout(60)


def _mcap_bytes(record: Message | MessageIndex | Chunk) -> bytes:
    builder = RecordBuilder()
    record.write(builder)
    return builder.end()


def test_message_records_are_mcaps_own() -> None:
    builder = ChunkBuilder()
    builder.add(3, 17, 5_000_000, 1_700_000_000_000_000_000, b'{"a":1}')
    builder.add(2, 4_294_967_295, 10_000_000, 1_700_000_000_000_000_001, b"")
    chunk = builder.close()
    assert chunk is not None
    expected = _mcap_bytes(
        Message(
            channel_id=3,
            sequence=17,
            log_time=5_000_000,
            publish_time=1_700_000_000_000_000_000,
            data=b'{"a":1}',
        )
    ) + _mcap_bytes(
        Message(
            channel_id=2,
            sequence=4_294_967_295,
            log_time=10_000_000,
            publish_time=1_700_000_000_000_000_001,
            data=b"",
        )
    )
    assert bytes(chunk.records) == expected
    assert chunk.index == {3: [5_000_000, 0], 2: [10_000_000, len(expected) - 31]}
    assert (chunk.message_start_time, chunk.message_end_time, chunk.message_count) == (
        5_000_000,
        10_000_000,
        2,
    )
    assert builder.close() is None  # a new, empty chunk


def test_a_chunk_spans_its_earliest_to_its_latest_message_in_any_order() -> None:
    """Events may carry a loop time before the tick just added: the chunk's span still covers them."""
    builder = ChunkBuilder()
    for log_time in (5, 3, 7, 6, 2, 7):
        builder.add(1, 0, log_time, 0, b"")
    chunk = builder.close()
    assert chunk is not None
    assert (chunk.message_start_time, chunk.message_end_time) == (2, 7)


def test_index_and_chunk_records_are_mcaps_own() -> None:
    entries = [5, 0, 7, 40, 9, 80]
    assert message_index_record(4, entries) == _mcap_bytes(
        MessageIndex(channel_id=4, records=[(5, 0), (7, 40), (9, 80)])
    )
    data = b"compressed bytes"
    chunk = Chunk(
        message_start_time=1,
        message_end_time=2,
        uncompressed_size=300,
        uncompressed_crc=0xDEADBEEF,
        compression="zstd",
        data=data,
    )
    assert chunk_record_prefix(1, 2, 300, 0xDEADBEEF, "zstd", len(data)) + data == _mcap_bytes(chunk)


class FakeWall:
    def __init__(self) -> None:
        self.now_s = 100.0

    def __call__(self) -> float:
        return self.now_s


def test_a_chunk_holds_at_most_one_second_of_loop_time() -> None:
    wall = FakeWall()
    policy = ChunkPolicy(wall_clock=wall)
    closes = []
    for tick in range(1000):
        if policy.due(tick * PERIOD_S, PERIOD_S):
            closes.append(tick)
            policy.closed()
    assert closes[:3] == [199, 399, 599]  # 200 ticks of 5 ms: 1.0 s each


def test_a_chunk_stays_open_at_most_half_a_second_of_wall_time() -> None:
    wall = FakeWall()
    policy = ChunkPolicy(wall_clock=wall)
    closes = []
    for tick in range(100):
        wall.now_s += 0.125  # a slow loop: 125 ms of wall time per 5 ms tick
        if policy.due(tick * PERIOD_S, PERIOD_S):
            closes.append(tick)
            policy.closed()
    # Opened at the first tick's wall time; due once 0.5 s have passed since (4 ticks later).
    assert closes[:3] == [4, 9, 14]


@pytest.mark.parametrize("transient", [False, True], ids=["disk_full", "one_failed_write"])
def test_a_failing_disk_ends_the_recording_not_the_run(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, transient: bool
) -> None:
    """The recording stops at the first failed write, even if later writes would succeed: the file is a
    clean prefix of the run, with no summary or footer after the gap."""
    calls = {"n": 0}
    real = mcap_file.McapFile._write_chunk

    def write_chunk(self: mcap_file.McapFile, chunk: mcap_file.ClosedChunk) -> None:
        calls["n"] += 1
        if calls["n"] > 2 and not (transient and calls["n"] > 3):  # the start chunk and one of ticks
            raise OSError(28, "No space left on device")
        real(self, chunk)

    monkeypatch.setattr(mcap_file.McapFile, "_write_chunk", write_chunk)
    path = tmp_path / "full.mcap"
    result = execute(prepare(RunRequest(DOG, 0.1)), options=LoopOptions(end_at_s=5.0), record_path=path)
    assert len(result.record.columns["t_s"]) == round(5.0 / PERIOD_S)  # the run went on to its end
    recording = load(path)
    assert recording.truncated  # no end message: the recording stopped at the failure
    assert recording.extent.truncated  # and no summary or footer either
    assert len(recording.record.columns["t_s"]) == round(1.0 / PERIOD_S)


def test_a_tick_without_readings_records_nulls_and_the_read_errors() -> None:
    inputs = TickInputs(
        t_s=1.25,
        wrench=None,
        new_sample=False,
        feed_force_n=math.nan,
        vertical_force_n=math.nan,
        joints=None,
        cutter=None,
        console=None,
        read_errors={"arm": "link down: NaN in reply", "force_sensor": "timeout"},
    )
    result = GateResult(None, False, 0.0, vetoed=True, clamped=False, reason="fault latched")
    message = orjson.loads(
        encode(
            tick_message(
                TickOutcome(
                    250,
                    inputs,
                    Command.hold(SPINDLE_OFF),
                    GateMode.LATCHED,
                    result,
                    CLEAR,
                    State.FAULT,
                    Stage.HOLDING,
                    FaultCode.ARM_COMM_LOST,
                    None,
                )
            )
        )
    )
    assert tuple(message) == TICK_FIELD_NAMES
    assert message["read_errors"] == {"arm": "link down: NaN in reply", "force_sensor": "timeout"}
    assert message["gate_mode"] == "latched" and message["latched"] == "arm_comm_lost"
    assert message["trips"] == [] and message["gate_reason"] == "fault latched"
    readings = [n for n in TICK_FIELD_NAMES if n not in ("t_s", "tick", "state", "stage", "read_errors")]
    readings = [
        n
        for n in readings
        if not n.startswith(("cmd_", "gate_", "spindle_on", "trips", "latched", "sample_new", "drift_"))
    ]
    assert all(message[n] is None for n in readings), [n for n in readings if message[n] is not None]
    # The drift correction is no reading: without one nothing is corrected.
    assert message["drift_feed_n"] == 0.0 and message["drift_vertical_n"] == 0.0
    row = record_row(message)
    assert row[:2] == (1.25, float(STATE_INDEX["fault"]))
    assert all(math.isnan(v) for v in row[2:10])  # forces, positions, truth: NaN
    assert row[-3:] == (1.0, 1.0, 0.0)  # fault latched, motion held, spindle off


def test_event_log_levels() -> None:
    """Faults are errors and a refused acknowledgement a warning on ``/cranifsm/log``; the rest info."""
    assert {log_level(e) for e in ("fault_latched", "fault_further", "fault_after_end")} == {
        schemas.LOG_ERROR
    }
    assert log_level("acknowledge_refused") == schemas.LOG_WARNING
    assert log_level("state_entered") == log_level("fault_cleared") == schemas.LOG_INFO


def test_finish_twice_writes_one_end(tmp_path: Path) -> None:
    path = tmp_path / "twice.mcap"
    recorder = Recorder(path, PERIOD_S)
    recorder.start({"t_s": 0.0}, {})
    recorder.finish({"t_s": 0.0, "final_state": "done"})
    recorder.finish({"t_s": 1.0, "final_state": "fault"})  # a no-op: no second end, and no error
    assert recorder.failed is None
    ends = [
        orjson.loads(m.data)
        for _, channel, m in make_reader(path.open("rb")).iter_messages()
        if channel.topic == schemas.TOPIC_RUN and orjson.loads(m.data)["kind"] == schemas.RUN_END
    ]
    assert [e["final_state"] for e in ends] == ["done"]


def test_a_run_that_raises_still_finishes_its_recording_with_the_error(tmp_path: Path) -> None:
    """``execute`` re-raises, and the recording is whole: its end message names the error."""

    def failing_hook(inputs: TickInputs, procedure: object, hardware: object) -> None:
        if inputs.t_s >= 1.0:
            raise RuntimeError("operator hook failed")

    path = tmp_path / "raised.mcap"
    with pytest.raises(RuntimeError, match="operator hook failed"):
        execute(prepare(RunRequest(DOG, 0.1)), on_tick=failing_hook, record_path=path)
    recording = load(path)
    assert recording.end is not None and not recording.extent.truncated
    assert recording.end["error"] == "RuntimeError: operator hook failed"
    assert recording.end["final_state"] is None
    assert recording.end["ticks"] == len(recording.record.columns["t_s"]) == round(1.0 / PERIOD_S)

"""Recovery of truncated and killed recordings: every complete chunk is kept, the result is a valid bag."""

from __future__ import annotations

import pytest
from mcap.reader import make_reader
from mcap.records import Message
from mcap.stream_reader import StreamReader, breakup_chunk
from rosbags.highlevel import AnyReader

from colpitts_analysis.cli import main
from colpitts_recorder.metadata import read_metadata
from colpitts_recorder.recover import RecoverError, recover


@pytest.fixture(scope="module")
def bag(simulated_bag):
    return simulated_bag(t_final=1.5, enable_at=0.5, chunk_size=8192)


def _chunks(path):
    with open(path, "rb") as stream:
        summary = make_reader(stream).get_summary()
    return sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)


def _messages_in(path, chunk_index):
    """Messages in one chunk, read at its offset from the summary's chunk index."""
    with open(path, "rb") as stream:
        stream.seek(chunk_index.chunk_start_offset)
        chunk = next(iter(StreamReader(stream, skip_magic=True, emit_chunks=True).records))
    return sum(isinstance(r, Message) for r in breakup_chunk(chunk))


def _killed_copy(bag, tmp_path, cut):
    """A copy of the bag's .mcap cut at byte ``cut``, without metadata.yaml: a killed recorder's leftovers."""
    killed = tmp_path / "killed"
    killed.mkdir()
    data = (bag / "run_0.mcap").read_bytes()
    (killed / "killed_0.mcap").write_bytes(data[:cut])
    return killed


@pytest.mark.parametrize("which", [3, 10, -2])
def test_truncated_inside_a_chunk_keeps_the_chunks_before_it(bag, tmp_path, which):
    chunks = _chunks(bag / "run_0.mcap")
    cut_chunk = chunks[which]
    killed = _killed_copy(bag, tmp_path, cut_chunk.chunk_start_offset + cut_chunk.chunk_length // 2)
    before = [c for c in chunks if c.chunk_start_offset < cut_chunk.chunk_start_offset]
    expected = sum(_messages_in(bag / "run_0.mcap", c) for c in before)
    result = recover(killed, tmp_path / "out")
    assert result.total == expected
    assert result.problem
    metadata = read_metadata(tmp_path / "out")
    assert metadata.message_count == expected
    with AnyReader([tmp_path / "out"]) as reader:
        assert sum(c.msgcount for c in reader.connections) == expected
        steps = [
            reader.deserialize(raw, c.msgtype).step for c, _, raw in reader.messages() if c.topic == "/master/state"
        ]
    assert steps == list(range(len(steps)))


def test_a_finished_bag_is_recovered_whole(bag, tmp_path):
    result = recover(bag, tmp_path / "copy")
    assert result.problem == ""
    assert result.total == read_metadata(bag).message_count
    assert {t.name: t.message_count for t in read_metadata(tmp_path / "copy").topics} == result.kept


def test_recover_refuses_bad_sources_and_existing_outputs(bag, tmp_path):
    with pytest.raises(RecoverError, match=r"no \.mcap"):
        recover(tmp_path, tmp_path / "x")
    (tmp_path / "junk").mkdir()
    (tmp_path / "junk" / "a.mcap").write_bytes(b"not an mcap at all")
    with pytest.raises(RecoverError, match="not an MCAP file"):
        recover(tmp_path / "junk", tmp_path / "y")
    with pytest.raises(RecoverError, match="not overwriting"):
        recover(bag, bag)


def test_recover_cli_says_how_many_it_kept(bag, tmp_path, capsys):
    chunks = _chunks(bag / "run_0.mcap")
    killed = _killed_copy(bag, tmp_path, chunks[5].chunk_start_offset + 7)
    assert main(["recover", str(killed), "--out", str(tmp_path / "new")]) == 0
    out = capsys.readouterr().out
    kept = read_metadata(tmp_path / "new").message_count
    assert f"recovered {kept} messages" in out
    assert main(["report", str(tmp_path / "new"), "--no-figures"]) == 0
    assert main(["recover", str(tmp_path / "nothing-here")]) == 2
    assert "not a directory" in capsys.readouterr().err

"""Recovery of truncated and killed recordings: every complete chunk is kept, the result is a valid bag."""

from __future__ import annotations

import json

import pytest
from mcap.reader import make_reader
from mcap.records import Message
from mcap.stream_reader import StreamReader, breakup_chunk
from rosbags.highlevel import AnyReader

from colpitts_analysis.cli import main
from colpitts_analysis.simulated_bag import write_trajectory_bag
from colpitts_core.gains import Gains
from colpitts_core.scenario import Scenario
from colpitts_core.simulate import simulate
from colpitts_recorder.bag_writer import WriterOptions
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
    assert result.problems and not result.lossless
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
    assert result.lossless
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


def test_recover_cli_says_how_many_it_kept_and_report_does_not_pass_the_salvage(bag, tmp_path, capsys):
    chunks = _chunks(bag / "run_0.mcap")
    killed = _killed_copy(bag, tmp_path, chunks[5].chunk_start_offset + 7)
    assert main(["recover", str(killed), "--out", str(tmp_path / "new")]) == 1  # a part only: not a clean 0
    out, err = capsys.readouterr()
    kept = read_metadata(tmp_path / "new").message_count
    assert f"recovered {kept} messages" in out
    [line] = err.strip().splitlines()
    assert line.startswith(f"colpitts_analysis: error: salvaged {kept} messages; lost: torn or corrupt record at")
    assert "killed_0.mcap" in line
    # The salvage is marked as such, and its report is a negative verdict, not a clean exit 0.
    recovered = json.loads(read_metadata(tmp_path / "new").custom_data["recovered"])
    assert recovered["from"] == [str(killed / "killed_0.mcap")] and recovered["problems"]
    assert main(["report", str(tmp_path / "new"), "--no-figures"]) == 1
    out, err = capsys.readouterr()
    assert f"RECOVERED from {killed / 'killed_0.mcap'}" in out and "RECOVERED, LOST: what followed" in out
    assert "INCOMPLETE: the bag holds steps 0.." in out
    assert "recovered with losses" in err and "incomplete" in err
    assert main(["recover", str(tmp_path / "nothing-here")]) == 2
    assert "not a directory" in capsys.readouterr().err


def test_a_finished_bag_recovered_whole_reports_clean(bag, tmp_path, capsys):
    assert main(["recover", str(bag), "--out", str(tmp_path / "copy")]) == 0
    assert main(["report", str(tmp_path / "copy"), "--no-figures"]) == 0
    assert "nothing lost" in capsys.readouterr().out


def test_a_killed_split_recording_is_recovered_from_all_its_files(tmp_path):
    trajectory = simulate(Scenario(dt=1e-3, t_final=1.5, enable_at=0.5), Gains(k1=0.0, k3=2.5))
    split = tmp_path / "split"
    write_trajectory_bag(split, trajectory, options=WriterOptions(chunk_size=8192, max_bag_duration_ns=4 * 10**8))
    files = [split / name for name in read_metadata(split).relative_file_paths]
    assert len(files) == 4
    expected = 0
    for path in files:
        chunks = _chunks(path)
        expected += sum(_messages_in(path, c) for c in (chunks if path != files[-1] else chunks[:-1]))
    # Killed: no metadata.yaml, and the last file cut inside its last chunk.
    (split / "metadata.yaml").unlink()
    files[-1].write_bytes(files[-1].read_bytes()[: _chunks(files[-1])[-1].chunk_start_offset + 7])
    result = recover(split, tmp_path / "out")
    assert result.sources == files and result.total == expected
    assert len(result.problems) == 1 and "split_3.mcap" in result.problems[0]
    with AnyReader([tmp_path / "out"]) as reader:
        steps = [
            reader.deserialize(raw, c.msgtype).step for c, _, raw in reader.messages() if c.topic == "/master/state"
        ]
    assert steps == list(range(len(steps))) and len(steps) > 1200

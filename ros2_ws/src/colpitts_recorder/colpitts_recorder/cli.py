"""``python -m colpitts_recorder DIR``: record the run's topics into the bag DIR until SIGINT/SIGTERM."""

from __future__ import annotations

import sys
from collections.abc import Sequence

from rclpy.utilities import remove_ros_args

from colpitts_core.cli_support import ArgumentParser, check_ros_domain_id, finite_float, positive_int, run_main
from colpitts_recorder.bag_writer import COMPRESSIONS, DEFAULT_CHUNK_SIZE, BagWriter, BagWriterError, WriterOptions
from colpitts_recorder.message_definitions import DefinitionNotFoundError
from colpitts_recorder.recorder_node import record

PROG = "colpitts_recorder"


def build_parser() -> ArgumentParser:
    parser = ArgumentParser(prog=PROG, description=__doc__)
    parser.add_argument("bag", metavar="DIR", help="bag directory to create (must not exist, or be empty)")
    parser.add_argument(
        "--compression", choices=sorted(COMPRESSIONS), default="zstd", help="MCAP chunk compression (default zstd)"
    )
    parser.add_argument(
        "--chunk-size",
        type=positive_int,
        default=DEFAULT_CHUNK_SIZE,
        help=f"uncompressed chunk size in bytes (default {DEFAULT_CHUNK_SIZE})",
    )
    parser.add_argument(
        "--flush-period",
        type=finite_float,
        default=0.25,
        help="seal and fsync the open chunk every this many wall seconds (default 0.25)",
    )
    parser.add_argument(
        "--batch-period",
        type=finite_float,
        default=0.005,
        help="after taking messages, let new ones queue this many seconds before the next take (default 0.005)",
    )
    parser.add_argument(
        "--no-sim-time", action="store_true", help="log times from the middleware's reception time instead of /clock"
    )
    parser.add_argument(
        "--drain-quiet",
        type=finite_float,
        default=0.5,
        help="on stop, drain until nothing arrived for this many seconds (default 0.5)",
    )
    parser.add_argument(
        "--drain-limit", type=finite_float, default=10.0, help="on stop, drain at most this many seconds (default 10)"
    )
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    def _main(argv: Sequence[str] | None) -> int:
        raw = list(sys.argv[1:] if argv is None else argv)
        options = build_parser().parse_args(remove_ros_args(raw))
        check_ros_domain_id()
        if options.batch_period < 0:
            raise ValueError(f"--batch-period must be >= 0, got {options.batch_period}")
        for name in ("flush_period", "drain_quiet", "drain_limit"):
            if getattr(options, name) <= 0:
                raise ValueError(f"--{name.replace('_', '-')} must be > 0, got {getattr(options, name)}")
        writer = BagWriter(options.bag, WriterOptions(compression=options.compression, chunk_size=options.chunk_size))
        record(
            options.bag,
            writer=writer,
            use_sim_time=not options.no_sim_time,
            flush_period=options.flush_period,
            batch_period=options.batch_period,
            drain_quiet=options.drain_quiet,
            drain_limit=options.drain_limit,
            args=raw,
        )
        return 0

    return run_main(_main, argv, prog=PROG, expected=(ValueError, BagWriterError, DefinitionNotFoundError, OSError))

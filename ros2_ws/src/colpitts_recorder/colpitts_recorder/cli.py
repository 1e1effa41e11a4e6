"""``python -m colpitts_recorder DIR``: record the run's topics into the bag DIR until SIGINT/SIGTERM.

Exit status 0 when stopped by a signal, 2 for bad options or a disk already below the margin (nothing recorded),
1 when the recording stopped early (low disk space, a write error: the bag is finished, and the line says why).
"""

from __future__ import annotations

import sys
from collections.abc import Sequence

from rclpy.utilities import remove_ros_args

from colpitts_core.cli_support import (
    ArgumentParser,
    check_ros_domain_id,
    finite_float,
    int_at_least,
    non_negative_finite,
    positive_int,
    run_main,
)
from colpitts_recorder.bag_writer import COMPRESSIONS, DEFAULT_CHUNK_SIZE, BagWriter, BagWriterError, WriterOptions
from colpitts_recorder.free_space import DEFAULT_MIN_FREE_SPACE, low_space
from colpitts_recorder.message_definitions import DefinitionNotFoundError
from colpitts_recorder.recorder_node import record

PROG = "colpitts_recorder"
STOPPED_EARLY_EXIT_STATUS = 1


def add_split_options(parser: ArgumentParser) -> None:
    """``--max-bag-size`` and ``--max-bag-duration``, rosbag2's options of the same names (the recorder's and the
    launcher's command lines)."""
    parser.add_argument(
        "--max-bag-size",
        type=int_at_least(0),
        default=0,
        metavar="BYTES",
        help="split the bag into a new .mcap file once the current one has this many bytes (default 0: never)",
    )
    parser.add_argument(
        "--max-bag-duration",
        type=non_negative_finite,
        default=0.0,
        metavar="SECONDS",
        help="split the bag into a new .mcap file once the current one spans this much log time (default 0: never)",
    )


def split_arguments(max_bag_size: int, max_bag_duration: float) -> tuple[str, ...]:
    """The recorder's command-line arguments for these split settings (none for the defaults)."""
    return (
        *(("--max-bag-size", str(max_bag_size)) if max_bag_size else ()),
        *(("--max-bag-duration", repr(max_bag_duration)) if max_bag_duration else ()),
    )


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
    add_split_options(parser)
    parser.add_argument(
        "--min-free-space",
        type=int_at_least(0),
        default=DEFAULT_MIN_FREE_SPACE,
        metavar="BYTES",
        help="refuse to start, or stop and finish the bag, when its disk has less free space "
        f"(default {DEFAULT_MIN_FREE_SPACE})",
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
        writer_options = WriterOptions(
            compression=options.compression,
            chunk_size=options.chunk_size,
            max_bag_size=options.max_bag_size,
            max_bag_duration_ns=round(options.max_bag_duration * 1e9),
        )
        low = low_space(options.bag, options.min_free_space)
        if low is not None:
            raise ValueError(f"not recording: {low}")
        result = record(
            options.bag,
            writer=BagWriter(options.bag, writer_options),
            use_sim_time=not options.no_sim_time,
            flush_period=options.flush_period,
            batch_period=options.batch_period,
            drain_quiet=options.drain_quiet,
            drain_limit=options.drain_limit,
            min_free_space=options.min_free_space,
            args=raw,
        )
        if result.stop_reason is not None:
            print(f"{PROG}: error: recording stopped, the bag is finished: {result.stop_reason}", file=sys.stderr)
            return STOPPED_EARLY_EXIT_STATUS
        return 0

    return run_main(_main, argv, prog=PROG, expected=(ValueError, BagWriterError, DefinitionNotFoundError, OSError))

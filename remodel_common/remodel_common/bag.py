"""ROS 2 recordings as MCAP files: what rosbag2's MCAP storage writes, without rosbag2.

rosbag2 is not on the pip route, so the suite writes the same file itself: one MCAP file, profile
``ros2``, each topic a channel with message encoding ``cdr`` and its type's definition as a
``ros2msg`` schema (the type's ``.msg`` text, then each type it uses, each after a line of 80 ``=``
and ``MSG: pkg/Type``, as rosbag2 writes it), and the publishers' QoS in the channel's
``offered_qos_profiles`` metadata. ``ros2 bag info``/``play`` on a full install, Foxglove, and
independent readers (``rosbags``, ``mcap``) open it.

Messages go in as the CDR bytes that DDS delivered (a raw subscription): nothing is decoded or
re-encoded on the way. Time stamps are passed in by the caller (nanoseconds; the recorder uses its
node's clock at receipt, as rosbag2 does).

No ROS here: this module is plain Python over the ``mcap`` package, tested directly.
"""

from __future__ import annotations

import importlib
import os
import re
import sys
import threading
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import Any

from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from .errors import BagError

PRIMITIVE_TYPES = frozenset({
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32", "uint32",
    "int64", "uint64", "string", "wstring",
})  # fmt: skip
SEPARATOR = "=" * 80
COMPRESSIONS = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}


def interface_search_paths() -> list[Path]:
    """Where interface definitions lie: each prefix of AMENT_PREFIX_PATH, then this Python's prefix.

    (The pip route has no AMENT_PREFIX_PATH; its message wheels install ``share/<pkg>/msg`` under the
    virtual environment's prefix.)
    """
    prefixes = [Path(p) for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    prefixes.append(Path(sys.prefix))
    return [p / "share" for p in dict.fromkeys(prefixes)]


def split_type_name(type_name: str) -> tuple[str, str, str]:
    """``pkg/msg/Type`` (or ``pkg/Type``) as (pkg, kind, Type); BagError if it is neither."""
    parts = type_name.split("/")
    if len(parts) == 3 and all(parts):
        return parts[0], parts[1], parts[2]
    if len(parts) == 2 and all(parts):
        return parts[0], "msg", parts[1]
    raise BagError(f"'{type_name}' is not a ROS interface type name (pkg/msg/Type)")


def message_type(type_name: str) -> Any:
    """The Python class of ``pkg/msg/Type``; BagError if it cannot be imported here."""
    package, kind, name = split_type_name(type_name)
    try:
        return getattr(importlib.import_module(f"{package}.{kind}"), name)
    except (ImportError, AttributeError) as exc:
        raise BagError(f"the type {type_name} cannot be imported here: {exc}") from exc


def _definition_text(package: str, name: str, search_paths: Sequence[Path]) -> str:
    for share in search_paths:
        path = share / package / "msg" / f"{name}.msg"
        if path.is_file():
            return path.read_text()
    where = ", ".join(str(s) for s in search_paths)
    raise BagError(f"no definition of {package}/msg/{name} (looked for {package}/msg/{name}.msg under {where})")


def _used_types(text: str, package: str) -> list[tuple[str, str]]:
    """The (package, Type) of each non-primitive field of a .msg text, in order (constants skipped)."""
    used = []
    for line in text.splitlines():
        tokens = line.split("#", 1)[0].split()
        if len(tokens) < 2 or "=" in tokens[1] or (len(tokens) > 2 and tokens[2].startswith("=")):
            continue  # blank, or a constant (``uint8 FOO=1``; constants are primitive)
        base = re.split(r"[<\[]", tokens[0])[0]  # ``string<=8``, ``int32[3]``, ``pkg/Type[]``
        if base in PRIMITIVE_TYPES:
            continue
        if "/" in base:
            pkg, _, type_name = base.rpartition("/")
            used.append((pkg.split("/")[0], type_name))
        elif base == "Header":
            used.append(("std_msgs", "Header"))
        else:
            used.append((package, base))
    return used


def message_definition(type_name: str, search_paths: Sequence[Path] | None = None) -> str:
    """The ``ros2msg`` definition of a message type, as rosbag2 stores it in an MCAP schema.

    The type's own ``.msg`` text, then every type it uses (depth first, each once), each after
    ``SEPARATOR`` and ``MSG: pkg/Type``. BagError names the first definition that cannot be found.
    """
    package, kind, name = split_type_name(type_name)
    if kind != "msg":
        raise BagError(f"'{type_name}': only message types are recorded (not {kind})")
    paths = list(search_paths) if search_paths is not None else interface_search_paths()
    root = _definition_text(package, name, paths)
    blocks: list[str] = []
    seen = {(package, name)}

    def visit(text: str, owner: str) -> None:
        for pkg, type_name_used in _used_types(text, owner):
            if (pkg, type_name_used) in seen:
                continue
            seen.add((pkg, type_name_used))
            used_text = _definition_text(pkg, type_name_used, paths)
            blocks.append(f"{SEPARATOR}\nMSG: {pkg}/{type_name_used}\n{used_text}")
            visit(used_text, pkg)

    visit(root, package)
    return "\n".join([root.rstrip("\n") + "\n", *blocks]) if blocks else root


@dataclass(frozen=True)
class QosOffer:
    """One publisher's offered QoS, as rosbag2 stores it (policy names in lower case)."""

    reliability: str = "reliable"  # reliable | best_effort
    durability: str = "volatile"  # volatile | transient_local
    history: str = "keep_last"
    depth: int = 10


def offered_qos_yaml(offers: Iterable[QosOffer]) -> str:
    """The ``offered_qos_profiles`` YAML of a channel (rosbag2 Jazzy's form; infinite times as 0/0)."""
    items = []
    for offer in offers:
        items.append(
            f"- history: {offer.history}\n  depth: {offer.depth}\n  reliability: {offer.reliability}\n"
            f"  durability: {offer.durability}\n  deadline:\n    sec: 0\n    nsec: 0\n  lifespan:\n"
            f"    sec: 0\n    nsec: 0\n  liveliness: automatic\n  liveliness_lease_duration:\n    sec: 0\n"
            f"    nsec: 0\n  avoid_ros_namespace_conventions: false"
        )
    return "\n".join(items)


@dataclass
class TopicRecord:
    """What a recording holds of one topic."""

    topic: str
    type_name: str
    count: int = 0
    bytes: int = 0
    offered_qos_yaml: str = ""

    @property
    def latched(self) -> bool:
        """Whether every publisher recorded offered transient-local durability (a latched topic)."""
        values = re.findall(r"^\s*durability:\s*(\S+)", self.offered_qos_yaml, flags=re.MULTILINE)
        return bool(values) and all(v == "transient_local" for v in values)


@dataclass
class BagWriter:
    """A recording being written; ``close()`` (or leaving the ``with``) finishes the file.

    ``add_topic`` once per topic, then ``write`` its messages' CDR bytes with their time stamps.
    A file is only readable once closed (its index and summary are written last).
    """

    path: Path
    compression: str = "zstd"
    chunk_size_bytes: int = 4 * 1024 * 1024
    search_paths: Sequence[Path] | None = None
    topics: dict[str, TopicRecord] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.compression not in COMPRESSIONS:
            raise BagError(f"compression '{self.compression}' is not one of {', '.join(COMPRESSIONS)}")
        self.path = Path(self.path)
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._stream = open(self.path, "wb")  # noqa: SIM115 (closed in close())
        except OSError as exc:
            raise BagError(f"cannot write the recording {self.path}: {exc.strerror}") from exc
        self._writer = Writer(
            self._stream, chunk_size=self.chunk_size_bytes, compression=COMPRESSIONS[self.compression]
        )
        self._writer.start(profile="ros2", library="remodel_common.bag")
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._closed = False
        # One writer, many threads: a channel record and a message written at once from two threads
        # interleave in the open chunk and corrupt it, so every record goes in under this lock.
        self._lock = threading.Lock()

    def add_topic(self, topic: str, type_name: str, offers: Sequence[QosOffer] = ()) -> None:
        """Make ``topic`` recordable; BagError if its type has no definition or the topic is taken."""
        text = message_definition(type_name, self.search_paths) if type_name not in self._schemas else ""
        metadata = {"offered_qos_profiles": offered_qos_yaml(offers)}
        with self._lock:
            if topic in self._channels:
                raise BagError(f"topic {topic} is already in the recording")
            if type_name not in self._schemas:
                self._schemas[type_name] = self._writer.register_schema(type_name, "ros2msg", text.encode())
            self._channels[topic] = self._writer.register_channel(topic, "cdr", self._schemas[type_name], metadata)
            self.topics[topic] = TopicRecord(topic, type_name, offered_qos_yaml=metadata["offered_qos_profiles"])

    def write(self, topic: str, stamp_ns: int, data: bytes) -> None:
        """One message of ``topic`` (its CDR bytes) received at ``stamp_ns``."""
        with self._lock:
            if self._closed:
                raise BagError(f"the recording {self.path} is closed")
            record = self.topics[topic]
            self._writer.add_message(
                self._channels[topic], log_time=stamp_ns, data=data, publish_time=stamp_ns, sequence=record.count
            )
            record.count += 1
            record.bytes += len(data)

    @property
    def closed(self) -> bool:
        return self._closed

    @property
    def message_count(self) -> int:
        return sum(r.count for r in self.topics.values())

    @property
    def byte_count(self) -> int:
        return sum(r.bytes for r in self.topics.values())

    def close(self) -> None:
        """Write the index and summary and close the file (again: nothing)."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            try:
                self._writer.finish()
            finally:
                self._stream.close()

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(
        self, kind: type[BaseException] | None, value: BaseException | None, traceback: TracebackType | None
    ) -> None:
        self.close()


@dataclass(frozen=True)
class BagMessage:
    """One recorded message: its topic, type (``pkg/msg/Type``), time stamp (ns) and CDR bytes."""

    topic: str
    type_name: str
    stamp_ns: int
    data: bytes


def _open_reader(path: Path):  # type: ignore[no-untyped-def]
    if not path.is_file():
        raise BagError(f"no recording at {path}")
    stream = open(path, "rb")  # noqa: SIM115 (the caller closes it)
    try:
        return stream, make_reader(stream)
    except McapError as exc:
        stream.close()
        raise BagError(f"{path} is not a readable MCAP recording: {exc}") from exc


def bag_topics(path: str | os.PathLike[str]) -> dict[str, TopicRecord]:
    """The topics of a recording with their types and message counts (from its summary)."""
    stream, reader = _open_reader(Path(path))
    with stream:
        try:
            summary = reader.get_summary()
        except McapError as exc:
            raise BagError(f"{path}: {exc} (was the recording closed?)") from exc
        if summary is None or summary.statistics is None:
            raise BagError(f"{path} has no summary (was the recording closed?)")
        topics = {}
        for channel_id, channel in summary.channels.items():
            schema = summary.schemas.get(channel.schema_id)
            count = summary.statistics.channel_message_counts.get(channel_id, 0)
            qos = channel.metadata.get("offered_qos_profiles", "")
            topics[channel.topic] = TopicRecord(channel.topic, schema.name if schema else "", count, 0, qos)
        return topics


def read_bag(path: str | os.PathLike[str], topics: Iterable[str] | None = None) -> Iterator[BagMessage]:
    """The messages of a recording (only ``topics``, when given) in time-stamp order."""
    wanted = None if topics is None else list(topics)
    stream, reader = _open_reader(Path(path))
    with stream:
        try:
            for schema, channel, message in reader.iter_messages(topics=wanted, log_time_order=True):
                yield BagMessage(channel.topic, schema.name if schema else "", message.log_time, message.data)
        except McapError as exc:
            raise BagError(f"{path}: {exc}") from exc

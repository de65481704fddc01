"""
Raw messages of a rosbag2/MCAP bag: the format layer of the bag reader.

A complete bag (``metadata.yaml`` and indexed MCAP files) is read through
``rosbags``. A single ``.mcap`` file given on its own (as ``ros2 bag info``
takes one) is a bag too. It, a bag without ``metadata.yaml``, and one whose
files rosbags cannot open (summary or footer missing: a killed recorder) are
read linearly, file by file, with the ``mcap`` library's stream reader, which
needs no summary; each file gives the messages of its complete records and
chunks, up to the first damaged byte. Every recovery from damage is reported
in ``warnings``.
"""
from __future__ import annotations

import re
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from mcap.exceptions import EndOfFile, InvalidMagic
from mcap.records import Channel, Footer, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from rosbags.rosbag2 import Reader
from rosbags.rosbag2.errors import ReaderError
from ruamel.yaml import YAML
from ruamel.yaml.error import YAMLError


MCAP = '.mcap'


class BagError(Exception):
    """A bag cannot be used; the one-line message names the file and the problem."""


@dataclass
class RawTopic:
    """One topic's messages in log-time order: type, log times (ns) and CDR bytes."""

    msgtype: str
    log_ns: np.ndarray
    data: list[bytes]


@dataclass
class RawBag:
    """Topic names and types of a bag, its first log time, and its raw messages."""

    path: Path
    topics: dict[str, str]
    start_ns: int
    warnings: list[str] = field(default_factory=list)
    _reader: Reader | None = None
    _loaded: dict[str, RawTopic] = field(default_factory=dict)

    def messages(self, topics: Iterable[str]) -> dict[str, RawTopic]:
        """Return the raw messages of ``topics`` (names present in the bag)."""
        topics = list(topics)
        wanted = [t for t in topics if t in self.topics and t not in self._loaded]
        if self._reader is not None and wanted:
            try:
                self._loaded.update(_read_with_rosbags(self._reader, wanted))
            except (ReaderError, OSError, ValueError) as exc:
                self.close()
                self.warnings.append(f'{self.path}: rosbags failed while reading'
                                     f' ({_one_line(exc)}); its files were read linearly')
                linear = _read_linearly(self.path, _bag_files(self.path), self.warnings)
                self.topics, self._loaded = linear.topics, linear._loaded
        return {t: self._loaded[t] for t in topics if t in self._loaded}

    def close(self) -> None:
        """Release the files (the raw messages already read stay available)."""
        if self._reader is not None:
            self._reader.close()
            self._reader = None

    def __enter__(self) -> RawBag:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def open_bag(path: Path | str) -> RawBag:
    """Open the bag ``path`` (a directory or one .mcap file); raise :class:`BagError` if not."""
    path = Path(path)
    warnings: list[str] = []
    if path.is_file() and path.suffix == MCAP:
        return _read_linearly(path, [path], warnings)
    if not path.is_dir():
        raise BagError(f'{path}: not a bag (a rosbag2 directory or an {MCAP} file)')
    if (path / 'metadata.yaml').is_file():
        try:
            reader = Reader(path)
            reader.open()
        except (ReaderError, OSError, KeyError, ValueError) as exc:
            warnings.append(f'{path}: rosbags cannot open the bag ({_one_line(exc)});'
                            ' its files were read linearly')
        else:
            topics = {c.topic: c.msgtype for c in reader.connections}
            return RawBag(path, topics, reader.start_time if reader.message_count else 0,
                          warnings, reader)
    else:
        warnings.append(f'{path}: no metadata.yaml (recorder killed?); its files were read'
                        ' linearly')
    return _read_linearly(path, _bag_files(path), warnings)


def _one_line(exc: BaseException) -> str:
    return ' '.join(str(exc).split()) or type(exc).__name__


def _read_with_rosbags(reader: Reader, topics: list[str]) -> dict[str, RawTopic]:
    log: dict[str, list[int]] = {t: [] for t in topics}
    data: dict[str, list[bytes]] = {t: [] for t in topics}
    types = {c.topic: c.msgtype for c in reader.connections}
    connections = [c for c in reader.connections if c.topic in log]
    for connection, stamp, raw in reader.messages(connections=connections):
        log[connection.topic].append(stamp)
        data[connection.topic].append(raw)
    # rosbags pairs the files' channels with metadata.yaml's topics by their QoS as well, and
    # yields nothing for a channel whose QoS differs (other writers): then read linearly.
    for topic in topics:
        listed = sum(c.msgcount for c in connections if c.topic == topic)
        if len(log[topic]) < listed:
            raise ValueError(f'{topic}: {len(log[topic])} of the {listed} messages metadata.yaml'
                             ' lists')
    return {t: RawTopic(types[t], np.asarray(log[t], np.int64), data[t]) for t in topics}


def _natural_key(path: Path) -> list[object]:
    return [int(s) if s.isdigit() else s for s in re.split(r'(\d+)', path.name)]


def _bag_files(path: Path) -> list[Path]:
    """
    Return the MCAP files of ``path``.

    As listed in metadata.yaml if it is readable, else by name.
    """
    listed: list[Path] = []
    try:
        info = YAML(typ='safe').load((path / 'metadata.yaml').read_text())
        listed = [path / p for p in info['rosbag2_bagfile_information']['relative_file_paths']]
    except (OSError, YAMLError, KeyError, TypeError):
        pass
    found = sorted(path.glob('*' + MCAP), key=_natural_key)
    return [p for p in listed if p.is_file()] + [p for p in found if p not in listed]


def _read_linearly(path: Path, files: list[Path], warnings: list[str]) -> RawBag:
    if not files:
        raise BagError(f'{path}: no .mcap file in the bag directory')
    topics: dict[str, str] = {}
    log: dict[str, list[int]] = {}
    data: dict[str, list[bytes]] = {}
    problems: list[str] = []
    spans: list[tuple[Path, dict[str, tuple[int, int]]]] = []
    for file in files:
        before = {topic: len(times) for topic, times in log.items()}
        problem = _scan_file(file, topics, log, data)
        if problem:
            problems.append(problem)
            warnings.append(problem)
        new = {topic: times[before.get(topic, 0):] for topic, times in log.items()}
        spans.append((file, {topic: (min(t), max(t)) for topic, t in new.items() if len(t) > 1}))
    _check_splits(path, spans)
    count = sum(len(v) for v in log.values())
    if not count:
        raise BagError(problems[0] if problems else f'{path}: the bag holds no message')
    loaded = {}
    for topic, stamps in log.items():
        order = np.argsort(np.asarray(stamps, np.int64), kind='stable')
        loaded[topic] = RawTopic(topics[topic], np.asarray(stamps, np.int64)[order],
                                 [data[topic][i] for i in order])
    start = min(int(t.log_ns[0]) for t in loaded.values() if len(t.log_ns))
    return RawBag(path, topics, start, warnings, None, loaded)


#: How far (ns) a topic's first log time in a file may precede its last in the file before,
#: in the splits of one recording (a recorder writes in order of receipt; a little
#: reordering at a split).
SPLIT_OVERLAP_NS = 1_000_000_000


def _check_splits(path: Path, spans: list[tuple[Path, dict[str, tuple[int, int]]]]) -> None:
    """
    Refuse files that overlap in log time: not the splits of one recording.

    ``spans`` are each file's path and, per topic of more than one message there, its
    first and last log time (ns), in reading order: per topic, as a tool may log each
    at its stamp, on clocks of its own, and repeat a latched message into each split.
    Flights recorded one per file into one folder (each from simulated time 0, say)
    would otherwise be read as one flight.
    """
    for (a, before), (b, after) in zip(spans, spans[1:]):
        for topic in sorted(before.keys() & after.keys()):
            end, start = before[topic][1], after[topic][0]
            if start < end - SPLIT_OVERLAP_NS:
                raise BagError(f'{path}: its files {a.name} and {b.name} overlap by'
                               f' {(end - start) / 1e9:.6g} s of log time ({topic}): not the'
                               ' splits of one recording; flights recorded one per file?'
                               f' Give the files one by one ({path}/*{MCAP})')


def _compressed_messages(record: Metadata) -> bool:
    """Tell whether rosbag2's metadata record says the file's messages are compressed."""
    return (record.name == 'rosbag2' and 'compression_mode: message'
            in record.metadata.get('serialized_metadata', ''))


def _scan_file(file: Path, topics: dict[str, str], log: dict[str, list[int]],
               data: dict[str, list[bytes]]) -> str | None:
    """Add the messages of one MCAP file; return a warning if it is incomplete or damaged."""
    schemas: dict[int, str] = {}
    channels: dict[int, str] = {}
    count = 0
    reason, at = 'no footer', 0
    with file.open('rb') as stream:
        try:
            for record in StreamReader(stream, record_size_limit=2**30).records:
                if isinstance(record, Message):
                    topic = channels.get(record.channel_id)
                    if topic is not None:
                        log[topic].append(record.log_time)
                        data[topic].append(record.data)
                        count += 1
                elif isinstance(record, Channel):
                    topic = record.topic
                    channels[record.id] = topic
                    topics.setdefault(topic, schemas.get(record.schema_id, ''))
                    log.setdefault(topic, [])
                    data.setdefault(topic, [])
                elif isinstance(record, Schema):
                    schemas[record.id] = record.name
                elif isinstance(record, Metadata) and _compressed_messages(record):
                    raise BagError(f'{file}: its messages are compressed one by one (rosbag2'
                                   ' message compression), which only rosbags reads: give the'
                                   ' bag directory with its metadata.yaml')
                elif isinstance(record, Footer):
                    return None
        except BagError:
            raise
        except InvalidMagic:
            return f'{file}: not an MCAP file (bad magic)'
        except EndOfFile:
            reason, at = 'the file ends mid-record', stream.tell()
        # A damaged file can fail anywhere in the record decoder; keep what came before.
        except Exception as exc:  # noqa: BLE001
            reason = f'a damaged record, which the mcap library reads as: {_one_line(exc)}'
            at = stream.tell()
    if count == 0:
        return f'{file}: truncated or damaged before its first complete message ({reason})'
    return (f'{file}: incomplete (no summary/footer, {reason} near byte {at});'
            f' recovered the {count} messages of the records complete before it')

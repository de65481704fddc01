"""
A rosbags MCAP writer that bounds what a killed process loses.

:class:`SplitWriter` is ``rosbags.rosbag2.Writer`` (version 9, MCAP storage)
with two additions:

* files are split by log time: a new ``<bag>_<n>.mcap`` is started once the
  current one spans ``split_duration``; every finished file is complete
  (summary and footer), so a SIGKILL leaves at most the last one incomplete;
* chunks are small and written through to the OS: a chunk is closed when it
  reaches ``chunk_bytes``, or when :meth:`SplitWriter.flush` is called (the
  recorder calls it periodically). A killed writer thus loses only its open
  chunk: the messages written since the last flush (or ``chunk_bytes`` of them).

``metadata.yaml`` is written by :meth:`close`, listing every file.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

from rosbags.interfaces import Connection
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.rosbag2.enums import CompressionMode
from rosbags.rosbag2.storage_mcap import McapWriter
from ruamel.yaml import YAML


class _ChunkedMcapFile(McapWriter):
    """One MCAP file of a split bag, with bounded, flushed chunks."""

    def __init__(self, bag: Path, name: str, compression: CompressionMode,
                 chunk_bytes: int) -> None:
        super().__init__(bag, compression)
        # McapWriter always creates <bag>/<bag>.mcap; give the open file its split name.
        target = bag / name
        self.path.rename(target)
        self.path = target
        self.chunk_bytes = chunk_bytes
        self.calls: list[tuple[str, Connection, Any]] = []

    def add_msgtype(self, connection: Connection) -> None:
        super().add_msgtype(connection)
        self.calls.append(('add_msgtype', connection, None))

    def add_connection(self, connection: Connection, offered_qos_profiles: str) -> None:
        super().add_connection(connection, offered_qos_profiles)
        self.calls.append(('add_connection', connection, offered_qos_profiles))

    def replay(self, calls: list[tuple[str, Connection, Any]]) -> None:
        """Declare the schemas and channels of a previous file again."""
        for method, connection, qos in calls:
            if method == 'add_msgtype':
                self.add_msgtype(connection)
            else:
                self.add_connection(connection, qos)

    def write(self, connection: Connection, timestamp: int, data: bytes | memoryview) -> None:
        super().write(connection, timestamp, data)
        if self.chunk.bio.tell() >= self.chunk_bytes:
            self.flush()

    def flush(self) -> None:
        """Close the open chunk (if it holds messages) and hand it to the OS."""
        if self.chunk.msgs:
            self.close_chunk()
            self.bio.flush()

    @property
    def message_count(self) -> int:
        return sum(self.channel_stats.values())

    def info(self) -> dict[str, Any]:
        """Return the file's entry of metadata.yaml ``files``."""
        count = self.message_count
        start = self.message_start_time if count else 0
        return {'path': self.path.name,
                'starting_time': {'nanoseconds_since_epoch': start},
                'duration': {'nanoseconds': max(0, self.message_end_time - start) if count else 0},
                'message_count': count}


class SplitWriter(Writer):
    """rosbag2 v9 MCAP writer with files split by log time and bounded chunks."""

    def __init__(self, path: Path | str, split_duration: float = 60.0,
                 chunk_bytes: int = 64 * 1024) -> None:
        super().__init__(path, version=9, storage_plugin=StoragePlugin.MCAP)
        self.split_ns = int(split_duration * 1e9)
        self.chunk_bytes = chunk_bytes
        self.files: list[dict[str, Any]] = []
        self.STORAGE_PLUGINS = {StoragePlugin.MCAP: self._new_file}

    def _new_file(self, path: Path, compression: CompressionMode) -> _ChunkedMcapFile:
        return _ChunkedMcapFile(path, f'{path.name}_{len(self.files)}.mcap', compression,
                                self.chunk_bytes)

    def write(self, connection: Connection, timestamp: int, data: bytes | memoryview) -> None:
        storage = self.storage
        if (isinstance(storage, _ChunkedMcapFile) and storage.message_count
                and timestamp - storage.message_start_time >= self.split_ns):
            self._split(storage)
        super().write(connection, timestamp, data)

    def _split(self, storage: _ChunkedMcapFile) -> None:
        self.files.append(storage.info())
        storage.close(self.version, '')
        self.storage = self._new_file(self.path, self.compression_mode)
        self.storage.replay(storage.calls)

    def flush(self) -> None:
        """Put every message written so far into a complete chunk on disk."""
        if isinstance(self.storage, _ChunkedMcapFile):
            self.storage.flush()

    def close(self) -> None:
        """Finish the last file and write metadata.yaml listing all files."""
        assert isinstance(self.storage, _ChunkedMcapFile)
        files = [*self.files, self.storage.info()]
        super().close()
        yaml = YAML(typ='safe')
        yaml.default_flow_style = False
        metadata = yaml.load(self.metapath.read_text('utf8'))
        info = metadata['rosbag2_bagfile_information']
        info['relative_file_paths'] = [f['path'] for f in files]
        info['files'] = files
        tmp = self.metapath.with_suffix('.yaml.tmp')
        with tmp.open('w', encoding='utf8') as out:
            yaml.dump(metadata, out)
        tmp.replace(self.metapath)

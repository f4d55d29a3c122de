"""Writing a rosbag2 bag as rosbag2 Jazzy writes it (bag_writer): rosbags' Writer, version 9, one
MCAP file, with the type hashes and offered QoS in the MCAP channels, `ros_distro: jazzy` and chunk
CRCs; a chunk is on disk at most CHUNK_SECONDS after its first message."""
import re
import time
import zlib
from collections import defaultdict


ROS_DISTRO = 'jazzy'   # the types are Jazzy's (typestore()); rosbag2 writes $ROS_DISTRO here
CHUNK_SECONDS = 1.0    # a recording is on disk up to this long ago (bag_writer)


def bag_writer(out):
    """A rosbags Writer (version 9, MCAP) whose bag says what rosbag2 Jazzy's would.

    rosbags alone writes `ros_distro: rosbags`, MCAP channels with only `offered_qos_profiles`,
    and chunks without a CRC. rosbag2 Jazzy (rosbag2_storage_mcap) puts `offered_qos_profiles` and
    `topic_type_hash` (RIHS01) in each channel's metadata, `ros_distro: jazzy` in metadata.yaml and
    in the MCAP's rosbag2 metadata record, and a CRC on every chunk (so corruption is found).
    """
    from io import BytesIO
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.rosbag2.storage_mcap import (Channel, McapWriter, write_channel, write_record, write_string,
                                              write_uint32, write_uint64)

    class JazzyMcapWriter(McapWriter):
        # a chunk is closed and flushed to the file at least every CHUNK_SECONDS (rosbags closes
        # one at 1 MiB only): a recorder killed mid-run leaves what it wrote up to then readable
        _chunk_opened = None

        def write(self, connection, timestamp, data):
            super().write(connection, timestamp, data)
            now = time.monotonic()
            if self._chunk_opened is None:
                self._chunk_opened = now
            if self.chunk.msgs and now - self._chunk_opened >= CHUNK_SECONDS:
                self.close_chunk()
                self.bio.flush()

        def add_connection(self, connection, offered_qos_profiles):
            metadata = BytesIO()
            for key, value in (('offered_qos_profiles', offered_qos_profiles),
                               ('topic_type_hash', connection.digest)):
                write_string(metadata, key)
                write_string(metadata, value)
            self.channels.append(Channel(connection.id, connection.msgtype, connection.topic,
                                         connection.ext.serialization_format, metadata.getvalue()))
            self.channel_stats[connection.id] = 0
            write_channel(self.chunk.bio, self.channels[-1], self.schemas)

        def close_chunk(self):
            # McapWriter.close_chunk with the chunk's CRC (the MCAP spec's uncompressed_crc)
            raw = self.chunk.bio.getvalue()
            rec = BytesIO()
            write_uint64(rec, self.chunk.message_start_time)
            write_uint64(rec, self.chunk.message_end_time)
            write_uint64(rec, len(raw))
            write_uint32(rec, zlib.crc32(raw))
            compressed = self.compressor(raw)
            write_string(rec, self.compression)
            write_uint64(rec, len(compressed))
            rec.write(compressed)
            chunk_start = self.bio.tell()
            write_record(self.bio, 0x06, rec)
            chunk_end = self.bio.tell()
            offsets = []
            for cid, msgs in self.chunk.msgs.items():
                offsets.append((cid, self.bio.tell()))
                rec = BytesIO()
                rec.write(cid.to_bytes(2, 'little'))
                write_uint32(rec, len(msgs) * 16)
                for ts, offset in msgs:
                    write_uint64(rec, ts)
                    write_uint64(rec, offset)
                write_record(self.bio, 0x07, rec)
            rec = BytesIO()
            write_uint64(rec, self.chunk.message_start_time)
            write_uint64(rec, self.chunk.message_end_time)
            write_uint64(rec, chunk_start)
            write_uint64(rec, chunk_end - chunk_start)
            write_uint32(rec, len(offsets) * 10)
            for cid, offset in offsets:
                rec.write(cid.to_bytes(2, 'little'))
                write_uint64(rec, offset)
            write_uint64(rec, self.bio.tell() - chunk_end)
            write_string(rec, self.compression)
            write_uint64(rec, len(compressed))
            write_uint64(rec, len(raw))
            self.chunks.append(rec)
            self.chunk = type(self.chunk)(2**63 - 1, 0, BytesIO(), defaultdict(list))
            self._chunk_opened = time.monotonic()

        def close(self, version, metadata):
            super().close(version, _with_distro(metadata))

    class JazzyWriter(Writer):
        STORAGE_PLUGINS = {**Writer.STORAGE_PLUGINS, StoragePlugin.MCAP: JazzyMcapWriter}

        def close(self):
            # Writer.close writes metadata.yaml last (tmp + rename); it is written to a side file
            # here and renamed into place with the distro set, so metadata.yaml still comes last
            final, self.metapath = self.metapath, self.metapath.with_name('.metadata.rosbags.yaml')
            try:
                super().close()
                text = _with_distro(self.metapath.read_text())
                tmp = final.with_suffix('.yaml.tmp')
                tmp.write_text(text)
                tmp.replace(final)
            finally:
                self.metapath.unlink(missing_ok=True)
                self.metapath = final

    return JazzyWriter(out, version=9, storage_plugin=StoragePlugin.MCAP)


def _with_distro(text):
    """metadata YAML (rosbags' own dump) with ros_distro set to ROS_DISTRO."""
    out, n = re.subn(r'(?m)^(\s*)ros_distro: rosbags$', rf'\g<1>ros_distro: {ROS_DISTRO}', text)
    if n != 1:
        raise RuntimeError('rosbags wrote no ros_distro line: the bag writer needs updating')
    return out

"""The checked MCAP scan every read of a bag goes through (McapScan), its limits and BagError.

Every record's opcode, length and fields are checked before anything is read or decompressed, and
one chunk at a time is held (MAX_CHUNK_BYTES); a file cut before its footer is read up to its last
whole record (cut). A damaged or foreign file is one BagError line for the user (exit 2).
"""
import errno
import os
import zlib
from dataclasses import dataclass


class BagError(ValueError):
    """A bag that cannot be read: one line for the user (caepso exits 2)."""


MCAP_MAGIC = b'\x89MCAP0\r\n'
METADATA_VERSIONS = range(1, 10)   # what rosbags reads (rosbag2 Jazzy writes 9)
# MCAP record opcodes (the ones read here; any other up to LAST_OPCODE, Data End, is skipped)
HEADER, FOOTER, SCHEMA, CHANNEL, MESSAGE, CHUNK = 0x01, 0x02, 0x03, 0x04, 0x05, 0x06
LAST_OPCODE = 0x0F
# the largest record, and the largest chunk once decompressed, read from a bag: its declared size is
# checked before anything is read or decompressed, and one chunk at a time is held. rosbag2 closes a
# chunk at 768 KiB and caepso record at 1 MiB (or a second); only a single message of more than
# this (none of a swarm's is near) would need more.
MAX_CHUNK_BYTES = 64 << 20
MAX_METADATA_BYTES = 16 << 20   # metadata.yaml: some hundred bytes a topic


@dataclass
class TopicInfo:
    """One topic of a bag as metadata.yaml lists it: name, type, message count, the QoS its
    publishers offered and the type hash."""
    name: str
    type: str
    count: int
    qos: list             # rosbags Qos of each publisher offer recorded
    type_hash: str = ''


class Damaged(Exception):
    """What McapScan finds wrong in a file before the point it is cut (the reader says it as
    BagError: damaged)."""


class _Cut(Exception):
    pass


def _u16(b, o):
    return int.from_bytes(b[o:o + 2], 'little')


def _u32(b, o):
    return int.from_bytes(b[o:o + 4], 'little')


def _u64(b, o):
    return int.from_bytes(b[o:o + 8], 'little')


def _string(b, o):
    """(str, next offset) of an MCAP string (uint32 length + UTF-8) at o inside record b."""
    n = _u32(b, o)
    if o + 4 + n > len(b):
        raise Damaged('a string runs past its record')
    try:
        return bytes(b[o + 4:o + 4 + n]).decode('utf-8', errors='strict'), o + 4 + n
    except UnicodeDecodeError:   # the summary section has no CRC: a flipped byte lands here
        raise Damaged('a string is not UTF-8') from None


def _string_map(b, o):
    n = _u32(b, o)
    end, o, out = o + 4 + n, o + 4, {}
    if end > len(b):
        raise Damaged('a map runs past its record')
    while o < end:
        k, o = _string(b, o)
        v, o = _string(b, o)
        out[k] = v
    return out, end


def _decompress(compression, data, size):
    """The chunk's data decompressed, never more than size + 1 bytes (size, already checked
    against MAX_CHUNK_BYTES, is what the chunk declares: a frame that inflates past it is cut
    there and found wrong by the length check, not decompressed whole)."""
    if compression == '':
        return bytes(data)
    if compression == 'zstd':
        from backports import zstd
        return zstd.ZstdDecompressor().decompress(data, max_length=size + 1)
    if compression == 'lz4':
        from lz4.frame import LZ4FrameDecompressor
        return LZ4FrameDecompressor().decompress(bytes(data), max_length=size + 1)
    raise Damaged(f'unknown chunk compression {compression!r}')


def _open_inside(path):
    """The storage file opened for reading, never through a symlink (O_NOFOLLOW: one put there
    after the metadata check is refused too)."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW)
    except OSError as e:
        if e.errno == errno.ELOOP:
            raise Damaged('it is a symbolic link: a bag is read from its own files only') from None
        raise
    return os.fdopen(fd, 'rb')


class McapScan:
    """One pass over an MCAP file: its schemas and channels, every record checked.

    complete: the file ends with a footer and the closing magic (as a writer leaves it on close).
    cut: the byte offset where an incomplete file stops making sense (a record that does not fit),
    None for a complete file. Anything inconsistent before that point (an unknown record, a chunk
    whose CRC, size or contents are wrong, a message of an unknown channel) is damage: Damaged.
    """

    def __init__(self, path):
        import mmap
        self.path = path
        self.schemas, self.channels = {}, {}   # id -> (name, encoding, data) / (topic, schema_id, encoding, metadata)
        self.messages = 0
        self.counts = {}      # channel id -> messages
        self.times = None     # (first, last) log time of the messages
        self.cut = None
        with _open_inside(path) as f:
            size = os.fstat(f.fileno()).st_size
            if size == 0:
                raise Damaged('the file is empty')
            if size < len(MCAP_MAGIC) or f.read(len(MCAP_MAGIC)) != MCAP_MAGIC[:size]:
                raise Damaged('not an MCAP file (no MCAP magic at its start)')
            if size < len(MCAP_MAGIC) + 9:
                self.complete, self.cut = False, size
                return
            f.seek(0)
            with mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ) as mm:
                self.complete = size >= 8 + 9 + 20 + 8 and mm[size - 8:] == MCAP_MAGIC and mm[size - 37] == FOOTER
                self._scan(mm, size)

    def _scan(self, mm, size, yield_messages=False):
        for _ in self.records(mm, size, yield_messages):
            pass

    def records(self, mm, size, yield_messages=True):
        """Walk the file; yields (channel_id, log_time, data) of each message when asked."""
        pos = len(MCAP_MAGIC)
        first = True
        try:
            while True:
                if pos + 9 > size:
                    raise _Cut(pos)
                op, length = mm[pos], _u64(mm, pos + 1)
                if not 1 <= op <= LAST_OPCODE:
                    raise Damaged(f'unknown record 0x{op:02x} at byte {pos}')
                if first and op != HEADER:
                    raise Damaged('no MCAP header record')
                first = False
                body_at = pos + 9
                if length > MAX_CHUNK_BYTES:
                    raise Damaged(f'a record of {length} bytes at byte {pos}: more than the {MAX_CHUNK_BYTES} '
                                  'bytes this reader takes')
                if body_at + length > size:
                    raise _Cut(pos)
                body = mm[body_at:body_at + length]
                if op == FOOTER:
                    if length != 20:
                        raise Damaged(f'a footer of {length} bytes at byte {pos}')
                    rest = size - (body_at + length)
                    if rest < len(MCAP_MAGIC) and bytes(mm[body_at + length:]) == MCAP_MAGIC[:rest]:
                        raise _Cut(pos)
                    if rest != len(MCAP_MAGIC) or bytes(mm[body_at + length:]) != MCAP_MAGIC:
                        raise Damaged(f'{rest} bytes after the footer at byte {pos}')
                    return
                if op == CHUNK:
                    yield from self._chunk(body, pos, yield_messages)
                else:
                    yield from self._record(op, body, pos, yield_messages)
                pos = body_at + length
        except _Cut as e:
            if self.complete:
                raise Damaged(f'a record at byte {e.args[0]} runs past the end of the file') from None
            self.cut = e.args[0]

    def _record(self, op, body, pos, yield_messages):
        if op == SCHEMA:
            sid = _u16(body, 0)
            name, o = _string(body, 2)
            encoding, o = _string(body, o)
            n = _u32(body, o)
            if o + 4 + n > len(body):
                raise Damaged(f'schema record at byte {pos} is inconsistent')
            try:
                self.schemas[sid] = (name, encoding, bytes(body[o + 4:o + 4 + n]).decode())
            except UnicodeDecodeError:
                raise Damaged(f'schema record at byte {pos} is not UTF-8') from None
        elif op == CHANNEL:
            cid, sid = _u16(body, 0), _u16(body, 2)
            topic, o = _string(body, 4)
            encoding, o = _string(body, o)
            metadata, o = _string_map(body, o)
            if sid and sid not in self.schemas:
                raise Damaged(f'channel {topic} at byte {pos} names an unknown schema {sid}')
            self.channels[cid] = (topic, sid, encoding, metadata)
        elif op == MESSAGE:
            if len(body) < 22:
                raise Damaged(f'message record at byte {pos} is too short')
            cid = _u16(body, 0)
            if cid not in self.channels:
                raise Damaged(f'message at byte {pos} on an unknown channel {cid}')
            self.messages += 1
            self.counts[cid] = self.counts.get(cid, 0) + 1
            stamp = _u64(body, 6)
            self.times = (min(self.times[0], stamp), max(self.times[1], stamp)) if self.times else (stamp, stamp)
            if yield_messages:
                yield cid, _u64(body, 6), bytes(body[22:])

    def _chunk(self, body, pos, yield_messages):
        if len(body) < 40:
            raise Damaged(f'chunk at byte {pos} is too short')
        size, crc = _u64(body, 16), _u32(body, 24)
        if size > MAX_CHUNK_BYTES:
            raise Damaged(f'chunk at byte {pos} declares {size} bytes uncompressed, more than the '
                          f'{MAX_CHUNK_BYTES} this reader decompresses')
        compression, o = _string(body, 28)
        n = _u64(body, o)
        if o + 8 + n != len(body):
            raise Damaged(f'chunk at byte {pos} is inconsistent')
        try:
            data = _decompress(compression, body[o + 8:], size)
        except Damaged:
            raise
        except Exception as e:
            raise Damaged(f'chunk at byte {pos} does not decompress ({e})') from None
        if len(data) != size:
            raise Damaged(f'chunk at byte {pos}: {len(data)} bytes instead of {size}')
        if crc and zlib.crc32(data) != crc:
            raise Damaged(f'chunk at byte {pos}: CRC mismatch (corrupted)')
        inner = memoryview(data)
        p = 0
        while p < size:
            if p + 9 > size:
                raise Damaged(f'chunk at byte {pos}: a record cut inside it')
            op, length = inner[p], _u64(inner, p + 1)
            if op not in (SCHEMA, CHANNEL, MESSAGE) or p + 9 + length > size:
                raise Damaged(f'chunk at byte {pos}: record 0x{op:02x} of {length} bytes inside it is wrong')
            yield from self._record(op, inner[p + 9:p + 9 + length], pos, yield_messages)
            p += 9 + length

    def iter_messages(self):
        """(channel_id, log_time, data) in file order, up to the cut."""
        import mmap
        with _open_inside(self.path) as f, mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ) as mm:
            size = len(mm)
            saved = (dict(self.schemas), dict(self.channels), self.messages, dict(self.counts), self.times, self.cut)
            try:
                yield from self.records(mm, size, True)
            finally:
                self.schemas, self.channels, self.messages, self.counts, self.times, self.cut = saved

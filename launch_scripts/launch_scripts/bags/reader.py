"""Opening a bag (open_bag, for `caepso report` and `caepso play`): metadata.yaml read and checked
(read_metadata), each MCAP file scanned (mcap.McapScan), a bag without metadata.yaml rebuilt from
its MCAP file; Bag gives its topics and messages, decoded with rosbags' types from the bag's own
schemas. is_bag tells a bag directory from a run directory."""
import os

from .mcap import BagError, Damaged, MAX_METADATA_BYTES, McapScan, METADATA_VERSIONS, TopicInfo


def _yaml_error(e):
    mark = getattr(e, 'problem_mark', None)
    why = getattr(e, 'problem', None) or str(e).splitlines()[0]
    return f'{why} (line {mark.line + 1})' if mark is not None else why


def read_metadata(bag):
    """metadata.yaml's rosbag2_bagfile_information, checked; BagError (one line) if it is not usable."""
    import yaml
    from caepso_common.safe_yaml import safe_load
    path = os.path.join(bag, 'metadata.yaml')
    if not os.path.isdir(bag):
        raise BagError(f'{bag}: no such bag (a bag is a directory with metadata.yaml)')
    if not os.path.isfile(path):
        raise BagError(f'{bag}: not a rosbag2 bag (no metadata.yaml)')
    if os.path.islink(path):
        raise BagError(f'{bag}: metadata.yaml is a symbolic link: a bag is read from its own files only')
    try:
        with open(path, 'rb') as f:
            raw = f.read(MAX_METADATA_BYTES + 1)
        if len(raw) > MAX_METADATA_BYTES:
            raise BagError(f'{bag}: metadata.yaml is larger than {MAX_METADATA_BYTES} bytes: not a bag\'s')
        text = raw.decode('utf-8')
    except (OSError, UnicodeDecodeError) as e:
        raise BagError(f'{bag}: metadata.yaml is unreadable ({e})') from None
    if not text.strip():
        raise BagError(f'{bag}: metadata.yaml is empty')
    try:
        doc = safe_load(text)   # an alias bomb is refused as a YAMLError
    except yaml.YAMLError as e:
        raise BagError(f'{bag}: metadata.yaml is not valid YAML: {_yaml_error(e)}') from None
    info = doc.get('rosbag2_bagfile_information') if isinstance(doc, dict) else None
    if not isinstance(info, dict):
        raise BagError(f'{bag}: metadata.yaml has no rosbag2_bagfile_information (truncated or not rosbag2)')
    version = info.get('version')
    if not isinstance(version, int) or isinstance(version, bool):
        raise BagError(f'{bag}: metadata.yaml has no version (truncated?)')
    if version not in METADATA_VERSIONS:
        raise BagError(f'{bag}: metadata.yaml version {version} is not one this reader knows '
                       f'(rosbag2 {METADATA_VERSIONS[0]}-{METADATA_VERSIONS[-1]}; Jazzy writes 9)')
    storage = info.get('storage_identifier')
    if storage != 'mcap':
        raise BagError(f'{bag}: stored as {storage!r}: caepso reads MCAP bags '
                       f'(ros2 bag record -s mcap, or caepso record)')
    if info.get('compression_mode') not in (None, ''):
        raise BagError(f'{bag}: compressed bags (compression_mode {info.get("compression_mode")!r}) are not '
                       f'read here; decompress it with ros2 bag convert')
    files = info.get('relative_file_paths')
    if not isinstance(files, list) or not files or not all(isinstance(f, str) and f for f in files):
        raise BagError(f'{bag}: metadata.yaml lists no storage file (truncated?)')
    for name in files:
        # a file of the bag, never one elsewhere (an absolute path or .. would read any file)
        if os.path.isabs(name) or os.path.normpath(name).startswith('..') or '/' in os.path.normpath(name):
            raise BagError(f'{bag}: metadata.yaml names {name!r}, which is not a file inside the bag')
        if os.path.islink(os.path.join(bag, name)):
            raise BagError(f'{bag}: {name} is a symbolic link: a bag is read from its own files only')
        if not os.path.isfile(os.path.join(bag, name)):
            raise BagError(f'{bag}: metadata.yaml names {name}, which is missing')
    topics = info.get('topics_with_message_count')
    if not isinstance(topics, list) or not all(
            isinstance(t, dict) and isinstance(t.get('topic_metadata'), dict)
            and isinstance(t['topic_metadata'].get('name'), str) and isinstance(t['topic_metadata'].get('type'), str)
            for t in topics):
        raise BagError(f'{bag}: metadata.yaml has no valid topic list (truncated?)')
    return info


class Bag:
    """A rosbag2 MCAP bag opened for reading, checked (open_bag)."""

    def __init__(self, path, info, files, scans):
        from rosbags.rosbag2.metadata import parse_qos
        self.path, self.info, self.files, self.scans = path, info, files, scans
        self.rebuilt = ''   # why metadata.yaml was rebuilt from the storage (open_bag), '' if it was read
        cut = [(f, s) for f, s in zip(files, scans) if not s.complete]
        self.truncated = ''
        if cut:
            name, at, size = os.path.basename(cut[0][0]), cut[0][1].cut, os.path.getsize(cut[0][0])
            self.truncated = (f'{name} is truncated at byte {size}, its end, without a footer' if at == size else
                              f'{name} is truncated at byte {at} of {size}') + ' (the recording did not close it)'
        self.topics = {}
        for t in info['topics_with_message_count']:
            meta = t['topic_metadata']
            try:
                offered = meta.get('offered_qos_profiles') or []
                if isinstance(offered, str):   # older bags, and MCAP channels: YAML in a string
                    from caepso_common.safe_yaml import safe_load
                    offered = safe_load(offered) or []
                qos = parse_qos(offered)
            except Exception as e:
                raise BagError(f'{path}: metadata.yaml: offered QoS of {meta["name"]} unreadable ({e})') from None
            self.topics[meta['name']] = TopicInfo(meta['name'], meta['type'], int(t.get('message_count') or 0),
                                                  qos, str(meta.get('type_description_hash') or ''))
        # the storage files must be this bag's: every channel a topic of metadata.yaml, same type
        for f, scan in zip(files, scans):
            for topic, sid, _, _ in scan.channels.values():
                schema = scan.schemas.get(sid, ('',))[0]
                known = self.topics.get(topic)
                if known is None or known.type != schema:
                    raise BagError(f'{path}: {os.path.basename(f)} holds {topic} ({schema}), which metadata.yaml '
                                   f'does not list: the file is not this bag\'s')
        self._store = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def close(self):
        """Nothing stays open between reads (each messages() opens its files); here so that a Bag
        is used as a context."""
        pass

    def _typestore(self):
        """The types of the schemas the bag carries (as AnyReader builds them)."""
        if self._store is None:
            from rosbags.typesys import Stores, get_types_from_idl, get_types_from_msg, get_typestore
            types = {}
            try:
                for scan in self.scans:
                    for name, encoding, data in scan.schemas.values():
                        if encoding == 'ros2msg':
                            _add_types(types, get_types_from_msg(data, name))
                        elif encoding == 'ros2idl':
                            sep = '=' * 80 + '\n'
                            for part in (data.split(sep)[1:] if data.startswith(sep + 'IDL: ') else ['\n' + data]):
                                _add_types(types, get_types_from_idl(part.split('\n', 1)[1]))
            except Exception as e:   # a schema that does not parse, or two of one name
                raise BagError(f'{self.path}: damaged: its schemas do not define its types ({one_line(e)})') from None
            store = get_typestore(Stores.EMPTY)
            try:
                store.register(types)
            except Exception as e:   # a forged schema: two definitions of one name, an unknown field type
                raise BagError(f'{self.path}: damaged: its schemas do not define its types ({one_line(e)})') from None
            self._store = store
        return self._store

    def messages(self, topics=None):
        """(topic, type, log_time_ns, raw) of every message (of `topics`), in file order (the order
        its writer wrote them, which is time order for one writer), up to the cut of a truncated
        file.

        Read by the scan, as open_bag checked it: one chunk decompressed at a time, its declared
        size checked first (MAX_CHUNK_BYTES). rosbags' reader is not used: it trusts the summary
        section's chunk index and holds every chunk of overlapping times at once.
        """
        wanted = None if topics is None else set(topics)
        try:
            for scan in self.scans:
                for cid, stamp, raw in scan.iter_messages():
                    topic, sid, _, _ = scan.channels[cid]
                    if wanted is None or topic in wanted:
                        yield topic, scan.schemas[sid][0], stamp, raw
        except BagError:
            raise
        except Damaged as e:
            raise BagError(f'{self.path}: damaged: {e}') from None
        except Exception as e:   # a record the scan did not expect
            raise BagError(f'{self.path}: damaged: {one_line(e)}') from None

    def deserialize(self, raw, msgtype):
        """One message's CDR bytes decoded as msgtype; a message that does not decode is a BagError
        (the bag is damaged), not a crash."""
        store = self._typestore()
        try:
            return store.deserialize_cdr(raw, msgtype)
        except Exception as e:
            raise BagError(f'{self.path}: damaged: a {msgtype} message does not decode ({one_line(e)})') from None


def _add_types(types, new):
    """types updated with new; a name defined twice otherwise (a schema forged under another's
    name, which every message of the first would be read as) is a BagError."""
    for name, definition in new.items():
        if name in types and types[name] != definition:
            raise ValueError(f'two schemas define {name} differently: one is forged')
        types[name] = definition


def one_line(e):
    """The first line of an exception's text (its type's name when it has none), for a BagError."""
    text = str(e).strip().splitlines()
    return text[0] if text else type(e).__name__


def open_bag(bag):
    """The one way report and play open a bag: every check, then a Bag. BagError: one line.

    Checks: the directory and metadata.yaml (present, not empty, YAML, rosbag2 version 1-9, MCAP
    storage, uncompressed, files inside the bag, present and not symbolic links, a topic list);
    each MCAP file scanned record by record (magic, header, record sizes, chunk sizes, CRCs and
    contents, channels and schemas) and matched against metadata.yaml. A file that stops before its
    footer (a recording killed, a copy cut short) is read up to the last whole record:
    Bag.truncated says so. A bag without metadata.yaml but with one MCAP file (a recorder killed
    before it closed the bag) has its metadata rebuilt from that file, as `ros2 bag reindex` does:
    Bag.rebuilt says so.
    """
    bag = str(bag)
    orphan = _unindexed_storage(bag)
    if orphan is not None:
        files = [os.path.join(bag, orphan)]
        scans = _scan_files(bag, files, expected_messages=True)
        info = _rebuilt_metadata(scans, [orphan])
        b = Bag(bag, info, files, scans)
        b.rebuilt = (f'metadata.yaml is missing (the recorder did not close the bag): rebuilt from {orphan}, '
                     f'{sum(s.messages for s in scans)} messages on {len(info["topics_with_message_count"])} topics')
        return b
    info = read_metadata(bag)
    files = [os.path.join(bag, name) for name in info['relative_file_paths']]
    scans = _scan_files(bag, files, any(t.get('message_count') for t in info['topics_with_message_count']))
    return Bag(bag, info, files, scans)


def _scan_files(bag, files, expected_messages):
    """McapScan of each file, any problem a BagError line."""
    scans = []
    for f in files:
        try:
            scans.append(McapScan(f))
        except Damaged as e:
            raise BagError(f'{bag}: {os.path.basename(f)} is damaged: {e}') from None
        except OSError as e:
            raise BagError(f'{bag}: {os.path.basename(f)} is unreadable: {e.strerror or e}') from None
        if not scans[-1].channels and scans[-1].cut is not None and scans[-1].messages == 0 and expected_messages:
            raise BagError(f'{bag}: {os.path.basename(f)} is truncated to {os.path.getsize(f)} bytes: '
                           f'nothing of the recording is left')
    return scans


def _unindexed_storage(bag):
    """The name of the one MCAP file of a bag directory without metadata.yaml, or None (a bag
    with its metadata, or a directory that is no bag); BagError if there are several (their order
    is not known) or the one is a symbolic link."""
    if not os.path.isdir(bag) or os.path.lexists(os.path.join(bag, 'metadata.yaml')):
        return None
    names = sorted(n for n in os.listdir(bag) if n.endswith('.mcap'))
    if not names:
        return None
    if len(names) > 1:
        raise BagError(f'{bag}: no metadata.yaml, and {len(names)} MCAP files whose order is not known: '
                       'rebuild it with ros2 bag reindex')
    if os.path.islink(os.path.join(bag, names[0])):
        raise BagError(f'{bag}: {names[0]} is a symbolic link: a bag is read from its own files only')
    return names[0]


def _rebuilt_metadata(scans, names):
    """rosbag2_bagfile_information of storage files as their scans found them: every channel a
    topic (type from its schema, offered QoS and type hash from its metadata), with its messages."""
    topics, first, last = {}, None, None
    for scan in scans:
        for cid, (topic, sid, encoding, meta) in scan.channels.items():
            t = topics.setdefault(topic, {'topic_metadata': {
                'name': topic, 'type': scan.schemas.get(sid, ('',))[0], 'serialization_format': encoding,
                'offered_qos_profiles': meta.get('offered_qos_profiles', ''),
                'type_description_hash': meta.get('topic_type_hash', '')}, 'message_count': 0})
            t['message_count'] += scan.counts.get(cid, 0)
        if scan.times:
            first = scan.times[0] if first is None else min(first, scan.times[0])
            last = scan.times[1] if last is None else max(last, scan.times[1])
    return {'version': 9, 'storage_identifier': 'mcap', 'relative_file_paths': list(names),
            'topics_with_message_count': list(topics.values()),
            'message_count': sum(t['message_count'] for t in topics.values()),
            'starting_time': {'nanoseconds_since_epoch': first or 0},
            'duration': {'nanoseconds': (last or 0) - (first or 0)}}


def is_bag(path):
    """Whether path is a bag directory (it holds metadata.yaml, or an MCAP file without it: a
    recording whose recorder was killed): what `caepso report` tells from a run directory."""
    return os.path.isfile(os.path.join(path, 'metadata.yaml')) or (
        os.path.isdir(path) and any(n.endswith('.mcap') for n in os.listdir(path)))

"""``bag check``: is this bag what rosbag2's reader (Jazzy, MCAP storage) needs?

Every finding is one line ``<where>: <what is wrong>``; an empty list means every check passed.
What is checked, and why rosbag2 cares:

* ``metadata.yaml`` (``ros2 bag info/play`` open the folder through it): root
  ``rosbag2_bagfile_information``, the fields of its version (``version`` <= 9,
  ``storage_identifier: mcap``, ``duration.nanoseconds``, ``starting_time.nanoseconds_since_epoch``,
  ``message_count``, ``topics_with_message_count`` with ``topic_metadata`` {name, type,
  serialization_format, offered_qos_profiles (a list in v9), type_description_hash}, ``compression_*``,
  ``relative_file_paths`` (files exist), ``files``, ``custom_data`` (a map), ``ros_distro``), and
  that its counts and times agree with the MCAP files;
* each MCAP file: magic, Header with profile ``ros2``, a closed file (DataEnd, summary, footer);
  Statistics (rosbag2 reads the bag's counts and times from it and fails without it), chunk indexes
  matching the chunks, message indexes after every chunk pointing at the right records (``ros2 bag
  play`` reads in log-time order through them); CRCs of chunks, data section and summary (where
  written: 0 means not computed); schemas encoded ``ros2msg``/``ros2idl``, named ``pkg/msg/Type``,
  complete (every type used is defined); channels with ``cdr`` encoding, a valid schema, metadata
  ``offered_qos_profiles`` (parseable v9 YAML) and ``topic_type_hash`` (``RIHS01_`` + 64 hex, equal to
  the installed type's hash when the type is installed); the ``rosbag2`` Metadata record with
  ``serialized_metadata``; absolute topic names; the first message of every topic decodes with its
  schema; no message of a topic with a ``ros2msg`` schema has bytes after the end of its last field
  (beyond CDR's padding of the message to a multiple of 4): rosbags refuses such a message ("CDR
  message size mismatch"). ``publish(msg)`` sends the exact size; the buffer of
  ``rclpy.serialization.serialize_message()`` has 4 or 8 bytes of slack when a ``float64[]`` is
  empty, so a bag written from it has them.
"""
from __future__ import annotations

import struct
import zlib
from pathlib import Path

import numpy as np

from robot_dynamics.bag import cdr, msgdefs
from robot_dynamics.bag import qos as qosmod
from robot_dynamics.bag.errors import BagError, UnknownMessageType
from robot_dynamics.bag.reader import FOOTER_LEN, MAGIC, MSG_HEADER, Bag, _gather, open_bag
from robot_dynamics.yaml_io import YAMLInputError, load_yaml_text

_REQUIRED = [  # (key, min version, type)
    ('version', 1, int), ('storage_identifier', 1, str), ('duration', 1, dict), ('starting_time', 1, dict),
    ('message_count', 1, int), ('topics_with_message_count', 1, list), ('relative_file_paths', 1, list),
    ('compression_format', 3, str), ('compression_mode', 3, str), ('files', 5, list),
    ('custom_data', 6, (dict, type(None))), ('ros_distro', 8, str)]


def check_bag(path) -> list:
    """Check a bag folder or ``.mcap`` file; return the findings (one string each)."""
    try:
        bag = open_bag(path, validate_crcs=False)
    except BagError as exc:
        return [str(exc)]
    findings = []
    try:
        if bag.folder is not None:
            findings += _check_metadata_yaml(bag)
        for fi, f in enumerate(bag.files):
            findings += [f'{f.path.name}: {m}' for m in _check_file(bag, fi)]
    finally:
        bag.close()
    return findings


# --- metadata.yaml --------------------------------------------------------------------------

def _check_metadata_yaml(bag: Bag) -> list:
    where = 'metadata.yaml'
    meta_path = bag.folder / 'metadata.yaml'
    if not meta_path.is_file():
        return [f'{where}: missing (the recording was not closed; rosbag2 cannot open the folder '
                f'until it is rebuilt, e.g. `robot-dynamics bag repair` or `ros2 bag reindex`)']
    out = []
    if bag.metadata is None:
        return [f'{where}: {p}' for p in bag.problems if p.startswith('metadata.yaml')] or \
               [f'{where}: not a rosbag2 metadata file']
    m = bag.metadata
    version = m.get('version')
    if not isinstance(version, int):
        return [f'{where}: version must be an integer, got {version!r}']
    if version > 9:
        out.append(f'{where}: version {version} is newer than Jazzy reads (9)')
    for key, since, typ in _REQUIRED:
        if version >= since and key not in m:
            out.append(f'{where}: missing {key} (required from version {since})')
        elif key in m and not isinstance(m[key], typ):
            out.append(f'{where}: {key} must be {_typename(typ)}, got {type(m[key]).__name__}')
    if m.get('storage_identifier') not in (None, 'mcap'):
        out.append(f'{where}: storage_identifier is {m.get("storage_identifier")!r}, expected mcap')
    for key, sub in (('duration', 'nanoseconds'), ('starting_time', 'nanoseconds_since_epoch')):
        if isinstance(m.get(key), dict) and not isinstance(m[key].get(sub), int):
            out.append(f'{where}: {key}.{sub} must be an integer, got {m[key].get(sub)!r}')
    if m.get('compression_mode') not in (None, ''):
        out.append(f'{where}: compression_mode is {m["compression_mode"]!r}: rosbag2 would decompress the '
                   f'files with its compressor plugin; MCAP chunk compression needs compression_mode ""')
    for i, name in enumerate(m.get('relative_file_paths') or []):
        if not isinstance(name, str) or not (bag.folder / Path(name).name).is_file():
            out.append(f'{where}: relative_file_paths[{i}] = {name!r} does not exist in {bag.folder}')
    for i, entry in enumerate(m.get('files') or []):
        if not isinstance(entry, dict):
            out.append(f'{where}: files[{i}] must be a mapping')
            continue
        for k in ('path', 'starting_time', 'duration', 'message_count'):
            if k not in entry:
                out.append(f'{where}: files[{i}] lacks {k}')
    topics = m.get('topics_with_message_count') or []
    seen = {}
    for i, entry in enumerate(topics if isinstance(topics, list) else []):
        tm = entry.get('topic_metadata') if isinstance(entry, dict) else None
        if not isinstance(tm, dict):
            out.append(f'{where}: topics_with_message_count[{i}] lacks topic_metadata')
            continue
        label = f'{where}: topic {tm.get("name", f"#{i}")}'
        for k, since in (('name', 1), ('type', 1), ('serialization_format', 1),
                         ('offered_qos_profiles', 4), ('type_description_hash', 7)):
            if version >= since and k not in tm:
                out.append(f'{label} lacks {k}')
        if not isinstance(entry.get('message_count'), int):
            out.append(f'{label}: message_count must be an integer')
        if tm.get('serialization_format') not in (None, 'cdr'):
            out.append(f'{label}: serialization_format is {tm["serialization_format"]!r}, expected cdr')
        profiles = tm.get('offered_qos_profiles')
        if version >= 9 and profiles is not None and not isinstance(profiles, list):
            out.append(f'{label}: offered_qos_profiles must be a YAML list in version 9, got '
                       f'{type(profiles).__name__}')
        else:
            try:
                qosmod.parse_profiles(profiles)
            except ValueError as exc:
                out.append(f'{label}: {exc}')
        seen[tm.get('name')] = (tm.get('type'), entry.get('message_count'))
    # agreement with the files
    for name, t in bag.topics.items():
        if name not in seen:
            out.append(f'{where}: topic {name} is in the MCAP file(s) but not listed')
            continue
        ytype, ycount = seen[name]
        if ytype != t.type:
            out.append(f'{where}: topic {name} has type {ytype}, the MCAP schema says {t.type}')
        if isinstance(ycount, int) and ycount != t.message_count:
            out.append(f'{where}: topic {name} message_count {ycount} but the files hold {t.message_count}')
    for name in seen:
        if name not in bag.topics:
            out.append(f'{where}: topic {name} is listed but no MCAP channel has it')
    if isinstance(m.get('message_count'), int) and m['message_count'] != bag.message_count:
        out.append(f'{where}: message_count {m["message_count"]} but the files hold {bag.message_count}')
    if bag.message_count:
        start = (m.get('starting_time') or {}).get('nanoseconds_since_epoch')
        dur = (m.get('duration') or {}).get('nanoseconds')
        if isinstance(start, int) and start != bag.start_time:
            out.append(f'{where}: starting_time {start} but the first message is logged at {bag.start_time}')
        if isinstance(dur, int) and dur != bag.end_time - bag.start_time:
            out.append(f'{where}: duration {dur} ns but the messages span {bag.end_time - bag.start_time} ns')
    return out


def _typename(typ):
    if isinstance(typ, tuple):
        return ' or '.join(_typename(t) for t in typ)
    return {dict: 'a mapping', list: 'a list', str: 'a string', int: 'an integer',
            type(None): 'null'}.get(typ, typ.__name__)


# --- one MCAP file ----------------------------------------------------------------------------

def _check_file(bag: Bag, fi: int) -> list:
    f = bag.files[fi]
    out = []
    if f.header is None:
        out.append('no Header record')
    elif f.header.profile != 'ros2':
        out.append(f'header profile is {f.header.profile!r}, expected ros2')
    out += [p for p in f.problems if p != 'no Header record at the start of the file']
    if f.footer is None:
        out.append('no footer: the file was not closed (no summary, no indexes for ros2 bag play)')
    elif f.summary is None:
        out.append('footer without a summary section (rosbag2 needs Statistics and chunk indexes)')
    with open(f.path, 'rb') as h:
        out += _check_crcs(bag, f, h)
    if f.summary is not None:
        out += _check_summary(f)
    out += _check_message_indexes(bag, fi)
    out += _check_schemas_channels(f)
    out += _check_rosbag2_record(bag, f)
    out += _check_first_messages(bag, fi)
    out += _check_message_ends(bag, fi)
    return out


def _check_crcs(bag: Bag, f, h) -> list:
    out = []
    for c in f.chunks:
        try:
            raw = bag.chunk_bytes(c)
        except BagError as exc:
            out.append(str(exc).split(': ', 1)[-1])
            continue
        if c.crc and zlib.crc32(raw) != c.crc:
            out.append(f'chunk at byte {c.offset}: CRC mismatch (stored {c.crc:08x}, computed '
                       f'{zlib.crc32(raw):08x}): the chunk is corrupt')
    if f.data_end is not None and f.data_crc:
        h.seek(0)
        crc, left = 0, f.data_end
        while left:
            block = h.read(min(left, 1 << 22))
            crc = zlib.crc32(block, crc)
            left -= len(block)
        if crc != f.data_crc:
            out.append(f'data section CRC mismatch (stored {f.data_crc:08x}, computed {crc:08x})')
    if f.footer is not None and f.footer[2] and f.footer[0]:
        footer_pos = f.size - len(MAGIC) - FOOTER_LEN
        h.seek(f.footer[0])
        crc = zlib.crc32(h.read(footer_pos - f.footer[0]))
        crc = zlib.crc32(struct.pack('<BQQQ', 0x02, 20, f.footer[0], f.footer[1]), crc)
        if crc != f.footer[2]:
            out.append(f'summary CRC mismatch (stored {f.footer[2]:08x}, computed {crc:08x})')
    return out


def _check_summary(f) -> list:
    out = []
    s = f.summary
    st = f.statistics
    if st is None:
        out.append('summary has no Statistics record (rosbag2 reads the message count and times from it)')
    else:
        counted = sum(f.channel_counts.values())
        if st.message_count != counted:
            out.append(f'Statistics message_count {st.message_count}, the chunks hold {counted}')
        for cid, n in f.channel_counts.items():
            if st.channel_message_counts.get(cid, 0) != n:
                out.append(f'Statistics count of channel {cid} is {st.channel_message_counts.get(cid, 0)}, '
                           f'the chunks hold {n}')
        if st.chunk_count != len(f.chunks):
            out.append(f'Statistics chunk_count {st.chunk_count}, the file has {len(f.chunks)} chunks')
        if f.chunks and counted:
            start = min(c.start_time for c in f.chunks)
            end = max(c.end_time for c in f.chunks)
            if (st.message_start_time, st.message_end_time) != (start, end):
                out.append(f'Statistics time range {st.message_start_time}..{st.message_end_time} differs '
                           f'from the chunks {start}..{end}')
    indexes = s.get('CHUNK_INDEX', [])
    if f.chunks and not indexes:
        out.append('summary has no chunk indexes (ros2 bag play reads chunks through them)')
    elif indexes:
        by_offset = {c.offset: c for c in f.chunks}
        for ci in indexes:
            c = by_offset.get(ci.chunk_start_offset)
            if c is None:
                out.append(f'chunk index points at byte {ci.chunk_start_offset}, where no chunk starts')
            elif (ci.chunk_length, ci.message_start_time, ci.message_end_time) != (c.length, c.start_time, c.end_time):
                out.append(f'chunk index for byte {c.offset} disagrees with the chunk (length or times)')
        if len(indexes) != len(f.chunks):
            out.append(f'{len(indexes)} chunk indexes for {len(f.chunks)} chunks')
        if all(ci.message_index_length == 0 for ci in indexes) and f.chunks:
            out.append('chunk indexes announce no message indexes (ros2 bag play cannot read in log-time order)')
    if f.channels and not s.get('CHANNEL'):
        out.append('summary does not repeat the channels')
    if f.schemas and not s.get('SCHEMA'):
        out.append('summary does not repeat the schemas')
    if f.metadata and not s.get('METADATA_INDEX'):
        out.append('summary has no metadata index (rosbag2 finds the rosbag2 record through it)')
    return out


def _check_message_indexes(bag: Bag, fi: int) -> list:
    f = bag.files[fi]
    out = []
    missing = [c for c in f.chunks if not c.index]
    if missing:
        out.append(f'{len(missing)} of {len(f.chunks)} chunks have no message index records after them '
                   f'(ros2 bag play needs them to read in log-time order)')
    for c in f.chunks:
        if not c.index:
            continue
        try:
            arr = np.frombuffer(bag.chunk_bytes(c), np.uint8)
        except BagError:
            continue
        present = bag._walk_offsets(arr.tobytes(), set(f.channels))
        for cid, offs in present.items():
            if offs.size and cid not in c.index:
                out.append(f'chunk at byte {c.offset}: channel {cid} has {offs.size} messages but no message index')
        for cid, (times, offs) in c.index.items():
            if offs.size == 0:
                continue
            if offs.max() + MSG_HEADER > arr.size:
                out.append(f'chunk at byte {c.offset}: message index of channel {cid} points past the chunk')
                continue
            ok = arr[offs] == 5
            ok &= _gather(arr, offs + 9, 2).view('<u2').ravel() == cid
            ok &= _gather(arr, offs + 15, 8).view('<u8').ravel().astype(np.int64) == times
            if not ok.all():
                out.append(f'chunk at byte {c.offset}: {int((~ok).sum())} message index entries of channel '
                           f'{cid} do not point at its messages')
            if offs.size != present.get(cid, np.zeros(0)).size:
                out.append(f'chunk at byte {c.offset}: message index of channel {cid} lists {offs.size} '
                           f'messages, the chunk holds {present.get(cid, np.zeros(0)).size}')
            if times.size and (times.min() < c.start_time or times.max() > c.end_time):
                out.append(f'chunk at byte {c.offset}: messages of channel {cid} lie outside the chunk\'s '
                           f'time range')
    return out


def _check_schemas_channels(f) -> list:
    out = []
    for sid, s in f.schemas.items():
        label = f'schema {s.name!r}'
        if s.encoding not in ('ros2msg', 'ros2idl'):
            out.append(f'{label}: encoding {s.encoding!r}, expected ros2msg (or ros2idl)')
        try:
            pkg, ns, typ = msgdefs.split_type(s.name)
            if s.name != f'{pkg}/{ns}/{typ}':
                out.append(f'{label}: name must be pkg/msg/Type as rosbag2 writes it')
        except UnknownMessageType:
            out.append(f'{label}: not a pkg/msg/Type name')
            continue
        if not s.data:
            out.append(f'{label}: empty message definition (readers cannot decode without one)')
        elif s.encoding == 'ros2msg':
            try:
                cdr.parse_schema(s.data.decode('utf-8'), s.name)
            except (cdr.NotColumnar, UnknownMessageType, UnicodeDecodeError) as exc:
                if 'not supported' not in str(exc):
                    out.append(f'{label}: incomplete or unparseable definition ({exc})')
    for cid, ch in f.channels.items():
        label = f'channel {ch.topic}'
        if not ch.topic.startswith('/'):
            out.append(f'{label}: topic name is not absolute (rosbag2 records /{ch.topic})')
        if ch.message_encoding != 'cdr':
            out.append(f'{label}: message encoding {ch.message_encoding!r}, expected cdr')
        schema = f.schemas.get(ch.schema_id)
        if schema is None:
            out.append(f'{label}: schema id {ch.schema_id} is not defined')
        if 'offered_qos_profiles' not in ch.metadata:
            out.append(f'{label}: metadata lacks offered_qos_profiles')
        else:
            try:
                qosmod.parse_profiles(ch.metadata['offered_qos_profiles'])
            except ValueError as exc:    # YAMLInputError included: one line naming offered_qos_profiles
                out.append(f'{label}: {exc}' if isinstance(exc, YAMLInputError)
                           else f'{label}: offered_qos_profiles: {exc}')
        h = ch.metadata.get('topic_type_hash')
        if h is None:
            out.append(f'{label}: metadata lacks topic_type_hash')
        elif not msgdefs.HASH_PATTERN.match(h):
            out.append(f'{label}: topic_type_hash {h!r} is not RIHS01_ followed by 64 hex digits')
        elif schema is not None:
            try:
                local = msgdefs.type_hash(schema.name)
            except UnknownMessageType:
                local = None
            if local is not None and local != h:
                out.append(f'{label}: recorded with a different definition of {schema.name} than the one '
                           f'installed here (hash {h[:19]}..., installed {local[:19]}...)')
    return out


def _check_rosbag2_record(bag: Bag, f) -> list:
    recs = [rec for _off, rec in f.metadata if rec.name == 'rosbag2']
    if not recs:
        return ['no rosbag2 Metadata record (rosbag2 then assumes metadata version 8 and misreads the '
                'QoS profiles)'] if f.closed else []
    text = recs[-1].metadata.get('serialized_metadata')
    if text is None:
        return ['rosbag2 Metadata record lacks serialized_metadata']
    try:
        doc = load_yaml_text(text, 'rosbag2 Metadata record: serialized_metadata')
    except YAMLInputError as exc:
        return [str(exc)]
    if not isinstance(doc, dict) or not isinstance(doc.get('version'), int):
        return ['rosbag2 Metadata record: serialized_metadata has no version']
    return []


def _check_first_messages(bag: Bag, fi: int) -> list:
    f = bag.files[fi]
    out = []
    todo = {cid for cid, n in f.channel_counts.items() if n}
    for c in f.chunks:
        if not todo:
            break
        if c.channels is not None and not (c.channels & todo):
            continue
        try:
            rows = bag._chunk_messages(c, todo)
        except BagError:
            continue
        for cid, _seq, _lt, _pt, data in rows:
            if cid not in todo:
                continue
            todo.discard(cid)
            ch = f.channels.get(cid)
            if ch is None:
                out.append(f'messages on channel id {cid}, which is not defined')
                continue
            schema = f.schemas.get(ch.schema_id)
            if schema is None or schema.encoding != 'ros2msg' or not schema.data:
                continue
            try:
                types = cdr.parse_schema(schema.data.decode('utf-8'), schema.name)
                cdr.layout_of(types, schema.name, data)
            except cdr.NotColumnar as exc:
                if 'not supported' not in str(exc) and 'encapsulation' not in str(exc):
                    out.append(f'channel {ch.topic}: the first message does not decode with its schema ({exc})')
    return out


def _check_message_ends(bag: Bag, fi: int) -> list:
    """Every message of the topics with a ``ros2msg`` schema, walked by layout (messages that share
    a layout share where their fields end): bytes after the last field."""
    f = bag.files[fi]
    decoders = {}
    for cid, ch in f.channels.items():
        schema = f.schemas.get(ch.schema_id)
        if not f.channel_counts.get(cid) or schema is None or schema.encoding != 'ros2msg' or not schema.data:
            continue
        try:
            decoders[cid] = cdr.ColumnDecoder(schema.data.decode('utf-8'), schema.name)
        except (cdr.NotColumnar, UnknownMessageType, UnicodeDecodeError):
            continue                     # the schema check says why
    if not decoders:
        return []
    counts = dict.fromkeys(decoders, 0)
    loose_layouts = {cid: [] for cid in decoders}       # messages walked one by one: their layouts

    def feed(rows):
        by = {}
        for cid, _seq, _lt, _pt, data in rows:
            if cid in decoders:
                by.setdefault((cid, len(data)), []).append(data)
        for (cid, length), datas in by.items():
            arr = np.frombuffer(b''.join(datas), np.uint8).reshape(len(datas), length)
            index = np.arange(counts[cid], counts[cid] + len(datas))
            counts[cid] += len(datas)
            try:
                decoders[cid].add(arr, index)
            except cdr.NotColumnar:      # some message does not walk: the others one by one
                dec = decoders[cid]
                for row in arr:
                    try:
                        loose_layouts[cid].append(cdr.layout_of(dec.types, dec.root, row))
                    except cdr.NotColumnar:
                        pass             # not this check's finding (the first-message check names it)

    wanted = set(decoders)
    for c in f.chunks:
        if c.channels is not None and not (c.channels & wanted):
            continue
        try:
            feed(bag._chunk_messages(c, wanted))
        except BagError:
            continue                     # reported by the CRC / structure checks
    if f.loose:
        feed([(m.cid, m.seq, m.lt, m.pt, m.data) for m in bag._read_loose(fi)])
    out = []
    for cid, dec in decoders.items():
        shapes = {}
        for g in dec.finish():
            if cdr.slack(g.layout):
                key = (g.layout.length, g.layout.end)
                shapes[key] = shapes.get(key, 0) + len(g.index)
        for lay in loose_layouts[cid]:
            if cdr.slack(lay):
                shapes[(lay.length, lay.end)] = shapes.get((lay.length, lay.end), 0) + 1
        if not shapes:
            continue
        bad = sum(shapes.values())
        (length, end), _n = max(shapes.items(), key=lambda kv: kv[1])
        extras = sorted({a - b for a, b in shapes})
        many = f'{extras[0]} to {extras[-1]}' if len(extras) > 1 else f'{extras[0]}'
        example = f'{length} bytes, the fields end at {end}'
        out.append(f'topic {f.channels[cid].topic}: {bad} of {counts[cid]} messages have {many} bytes after '
                   f'the end of their last field ({"e.g. " if len(shapes) > 1 else ""}{example}); strict '
                   f'readers (rosbags: "CDR message size mismatch") refuse them; publish(msg) sends the '
                   f'exact size, rclpy.serialization.serialize_message() may not')
    return out

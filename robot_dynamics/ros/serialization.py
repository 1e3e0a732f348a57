"""rclpy's (de)serialiser for the bag layer: message *objects* in and out of bags.

The bag layer (:mod:`robot_dynamics.bag`) is pure: it writes and reads CDR bytes, decodes columns
with numpy and whole messages from the bag's schema, and never imports rclpy nor a message package.
Everything that needs rclpy's generated message classes is here, on the ROS side:

* :func:`message_class` - ``'sensor_msgs/msg/JointState'`` -> ``sensor_msgs.msg.JointState``;
* :func:`serialize` - a message object as the CDR bytes ``publish(msg)`` sends (no slack bytes);
* :func:`write_message` - serialise a message object into a :class:`~robot_dynamics.bag.BagWriter`;
* :func:`decoded` - a bag's messages as rclpy message objects (schema decoding for types that are
  not installed);
* :func:`message_batch` - a :class:`~robot_dynamics.bag.batch.MessageBatch` whose template is a
  message object.
"""
from __future__ import annotations

import importlib
from typing import Callable, Iterator, Optional

from rclpy.serialization import deserialize_message, serialize_message

from robot_dynamics.bag import cdr
from robot_dynamics.bag.batch import MessageBatch
from robot_dynamics.bag.errors import UnknownMessageType
from robot_dynamics.bag.msgdefs import split_type, type_name_of
from robot_dynamics.bag.reader import Bag, BagMessage, TopicInfo
from robot_dynamics.bag.writer import BagWriter, absolute_topic

__all__ = ['decoded', 'message_batch', 'message_class', 'message_decoder', 'serialize', 'write_message']


def message_class(type_name: str) -> type:
    """The Python class of a message type (``sensor_msgs.msg.JointState``), imported on demand."""
    pkg, ns, name = split_type(type_name)
    try:
        module = importlib.import_module(f'{pkg}.{ns}')
        return getattr(module, name)
    except (ImportError, AttributeError) as exc:
        raise UnknownMessageType(f'{type_name}: cannot import {pkg}.{ns}.{name} ({exc}); is the '
                                 f'package installed in this Python?') from exc


def serialize(msg) -> bytes:
    """A message object serialised by rclpy and cut to the end of its last field: the bytes
    ``publish(msg)`` sends (``serialize_message`` alone may leave slack after empty sequences)."""
    raw = serialize_message(msg)
    name = '/'.join(split_type(type_name_of(msg)))
    return raw[:cdr.message_end(cdr.types_of(name), name, raw)]


def write_message(writer: BagWriter, topic: str, msg, log_time: int, publish_time: Optional[int] = None,
                  sequence: int = 0) -> None:
    """Serialise a message object as ``publish(msg)`` sends it (:func:`serialize`) and write it
    (the topic is added with no QoS offers if it is new); times in ns."""
    name = absolute_topic(topic)
    if name not in writer.topics:
        writer.add_topic(name, type_name_of(msg))
    writer.write(name, serialize(msg), log_time, publish_time, sequence)


def message_decoder(info: TopicInfo) -> Optional[Callable[[bytes], object]]:
    """rclpy's ``deserialize_message`` for the topic's type, or None when the type is not
    installed (the bag then decodes it from its schema)."""
    try:
        cls = message_class(info.type)
    except UnknownMessageType:
        return None
    return lambda data: deserialize_message(data, cls)


def decoded(bag: Bag, topics=None, order: str = 'log_time') -> Iterator[tuple[BagMessage, object]]:
    """``(BagMessage, rclpy message object)`` pairs of :meth:`Bag.decoded` (``mcap-ros2-support``
    objects from the bag's schema for a type that is not installed)."""
    return bag.decoded(topics, order, decoder_for=message_decoder)


def message_batch(template) -> MessageBatch:
    """A :class:`MessageBatch` of messages like ``template`` (an rclpy message object)."""
    return MessageBatch(type_name_of(template), serialize(template))

"""MCAP recordings with ROS 2 (CDR) messages, no ROS installation needed: the public names
of the modules that hold them, in one place.

==================================  =====================================================
module                              holds
==================================  =====================================================
:mod:`beaksense.io.mcap_schema`     topics, message definitions, fixed CDR layouts, stamps
:mod:`beaksense.io.mcap_writer`     :class:`McapRecordingWriter`, :func:`write_mcap`
:mod:`beaksense.io.mcap_sink`       :class:`LiveMcapSink` (a live session, host time)
:mod:`beaksense.io.mcap_records`    the container read record by record: chunks, CRCs,
                                    the ``beaksense`` metadata, the summary
:mod:`beaksense.io.mcap_reader`     the samples and their extras: :func:`read_mcap`,
                                    :func:`iter_mcap_samples`, :func:`iter_mcap_blocks`
==================================  =====================================================

The topics, frames, stamps and metadata are described in :mod:`beaksense.io.mcap_schema`
and ``docs/formats.md``.
"""

from __future__ import annotations

from beaksense.io.mcap_reader import (
    PAIRING_WINDOW,
    checked_sample,
    iter_mcap_blocks,
    iter_mcap_samples,
    read_mcap,
    samples_topic_of,
)
from beaksense.io.mcap_records import (
    CutShort,
    RawMessage,
    iter_records,
    mcap_metadata,
    mcap_summary,
    read_mcap_config,
    read_mcap_provenance,
)
from beaksense.io.mcap_schema import (
    BEAKSENSE_MSGS,
    CONTACT_ESTIMATE_MSG,
    CONTACT_EVENT_MSG,
    ESTIMATE_DEF,
    EVENT_DEF,
    EXTRAS_DEF,
    FORCE_ARROW_M_PER_N,
    FORMAT_VERSION,
    FRAME_ID,
    JOINT_DEF,
    JOINT_NAMES,
    LIVE_EXTRAS,
    MARKER_DEF,
    MAX_CHUNK_BYTES,
    PARENT_FRAME_ID,
    POINT_DEF,
    SAMPLE_DEF,
    SAMPLE_EXTRAS_MSG,
    SAMPLE_MSG,
    TF_DEF,
    TIME_BASES,
    TOPIC_ESTIMATE,
    TOPIC_EVENTS,
    TOPIC_EXTRAS,
    TOPIC_FORCE,
    TOPIC_FORCE_ARROW,
    TOPIC_JOINTS,
    TOPIC_PHASE,
    TOPIC_POINT,
    TOPIC_SAMPLES,
    TOPIC_TF,
    TOPIC_TF_STATIC,
    UINT8_DEF,
    WRENCH_DEF,
    event_message,
    force_arrow_marker,
    force_arrow_points,
    ns_of,
    ros_field_names,
    software_version,
    stamp_of_ns,
    wrench_at,
)
from beaksense.io.mcap_sink import LiveMcapSink
from beaksense.io.mcap_writer import McapRecordingWriter, write_mcap

__all__ = [
    "BEAKSENSE_MSGS",
    "CONTACT_ESTIMATE_MSG",
    "CONTACT_EVENT_MSG",
    "ESTIMATE_DEF",
    "EVENT_DEF",
    "EXTRAS_DEF",
    "FORCE_ARROW_M_PER_N",
    "FORMAT_VERSION",
    "FRAME_ID",
    "JOINT_DEF",
    "JOINT_NAMES",
    "LIVE_EXTRAS",
    "MARKER_DEF",
    "MAX_CHUNK_BYTES",
    "PAIRING_WINDOW",
    "PARENT_FRAME_ID",
    "POINT_DEF",
    "SAMPLE_DEF",
    "SAMPLE_EXTRAS_MSG",
    "SAMPLE_MSG",
    "TF_DEF",
    "TIME_BASES",
    "TOPIC_ESTIMATE",
    "TOPIC_EVENTS",
    "TOPIC_EXTRAS",
    "TOPIC_FORCE",
    "TOPIC_FORCE_ARROW",
    "TOPIC_JOINTS",
    "TOPIC_PHASE",
    "TOPIC_POINT",
    "TOPIC_SAMPLES",
    "TOPIC_TF",
    "TOPIC_TF_STATIC",
    "UINT8_DEF",
    "WRENCH_DEF",
    "CutShort",
    "LiveMcapSink",
    "McapRecordingWriter",
    "RawMessage",
    "checked_sample",
    "event_message",
    "force_arrow_marker",
    "force_arrow_points",
    "iter_mcap_blocks",
    "iter_mcap_samples",
    "iter_records",
    "mcap_metadata",
    "mcap_summary",
    "ns_of",
    "read_mcap",
    "read_mcap_config",
    "read_mcap_provenance",
    "ros_field_names",
    "samples_topic_of",
    "software_version",
    "stamp_of_ns",
    "wrench_at",
    "write_mcap",
]

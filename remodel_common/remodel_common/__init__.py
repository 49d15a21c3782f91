"""remodel_common: what every REMODEL package shares and nothing else.

The node runner and parameter specs (:mod:`.ros_cli`), the one error base
(:mod:`.errors`), the serial transport (:mod:`.serial_transport`), frames and
pose conversions (:mod:`.frames`, :mod:`.ros_conversions`), the topic names
(:mod:`.topics`), the pad-line convention of the tactile messages
(:mod:`.pad_line`), QoS profiles (:mod:`.qos`) and real-time scheduling
(:mod:`.realtime`). It imports no other package of the suite.
"""

__version__ = "0.1.0"

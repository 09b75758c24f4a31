"""Estimating logs that do not fit in memory: chunk by chunk, the observer's state carried, output streamed.

:func:`stream_estimate` gives the numbers of :func:`nldob.estimate_log` (bit
for bit) in memory that does not grow with the log's length, written as CSV,
NPZ or Parquet (Parquet needs ``pyarrow``: ``pip install "nldob[batch]"``,
imported only when a ``.parquet`` is written).
"""

from nldob.streaming.estimate import StreamedEstimate, open_stream, scan_log, stream_estimate
from nldob.streaming.writers import STREAM_FORMATS, stream_format

__all__ = [
    "STREAM_FORMATS",
    "StreamedEstimate",
    "open_stream",
    "scan_log",
    "stream_estimate",
    "stream_format",
]

"""The Python baseline of benches/analyze_stream.rs: read every waveform
block of a rotordaq MCAP with the `mcap` reader and its protobuf decoder,
then `scipy.signal.welch` per channel with the analyzer's parameters
(Hann, 0.5 Hz segments, 50 % overlap, mean removed). Prints the wall time.

    python benches/python/welch_mcap.py FILE.mcap
"""
import sys
import time
from collections import defaultdict

import numpy as np
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory
from scipy.signal import welch

t0 = time.perf_counter()
codes = defaultdict(list)
meta = {}
with open(sys.argv[1], "rb") as f:
    reader = make_reader(f, decoder_factories=[DecoderFactory()])
    for schema, channel, message, block in reader.iter_decoded_messages():
        if schema is None or schema.name != "rotordaq.WaveformBlock":
            continue
        codes[channel.topic].append(block.codes)
        meta[channel.topic] = (block.scale, block.offset, 1.0 / block.dt)
for topic, parts in codes.items():
    scale, offset, fs = meta[topic]
    x = np.frombuffer(b"".join(parts), dtype="<i2").astype(np.float64) * scale + offset
    n = int(round(fs / 0.5))
    f, p = welch(x, fs, window="hann", nperseg=n, noverlap=n // 2, detrend="constant")
    print(f"{topic}: {x.size} samples, max PSD at {f[np.argmax(p[1:]) + 1]:.2f} Hz")
print(f"python: {time.perf_counter() - t0:.2f} s")

#!/usr/bin/env python3
"""Writes the malformed-input corpus replayed by tests/suite/recording_malformed.rs.

Run from this folder: python3 make_corpus.py. Each file's expected error
(line or sample, and a message fragment) is in manifest.tsv. Uses only the
standard library (struct, gzip); line numbers below are 1-based physical lines.
"""
import gzip
import struct

def text(name, s):
    with open(name, "wb") as f:
        f.write(s.encode("utf-8"))

def wav(tag, channels, rate, bits, data, declared=None, fmt_extra=b""):
    block = channels * ((bits + 7) // 8)
    fmt = struct.pack("<HHIIHH", tag, channels, rate, rate * block, block, bits) + fmt_extra
    body = b"WAVE" + b"fmt " + struct.pack("<I", len(fmt)) + fmt
    body += b"data" + struct.pack("<I", len(data) if declared is None else declared) + data
    return b"RIFF" + struct.pack("<I", len(body)) + body

text("empty.csv", "")
text("blank_lines.csv", "\n\n  \n")
text("header_only.csv", "x,y,z\n")
text("preamble_only.txt", "# Sample rate: 512 Hz\nOperator: me\n")
text("ragged_short.csv", "# fs: 512\nx,y,z\n1,2,3\n4,5,6\n7,8\n")
text("ragged_long_crlf_bom.csv", "\ufeffx;y\r\n1,5;2,5\r\n3,5;4,5\r\n\r\n5;6;7\r\n")
text("nan_cell.csv", "fs: 100\nx,y\n1,2\nNaN,3\n")
text("inf_cell.tsv", "time\tx\n0\t1\n0.01\tinf\n")
text("text_cell.csv", "fs = 100\na,b\n1,2\n3,4\n5,oops\n")
text("jitter.csv", "time,x\n0.000,1\n0.001,2\n0.002,3\n0.003,4\n0.0045,5\n0.0055,6\n")
text("non_monotonic.csv", "# logger export\ntime [s],x [g]\n0,1\n0.5,2\n0.25,3\n")
text("zero_rate.csv", "Sampling frequency: 0 Hz\nx\n1\n2\n")
text("bad_rate_value.csv", "Sample rate: fast\nx\n1\n2\n")
text("no_rate.csv", "a1,a2\n1,2\n3,4\n")
text("no_header_no_rate.txt", "1 2 3\n4 5 6\n")
text("negative_flag.csv", "x\n1\n")
text("wrong_channel.csv", "# fs: 10\nx,y\n1,2\n")
text("rate_conflict.csv", "# Sample rate: 500 Hz\nt,x\n0,1\n0.001,2\n0.002,3\n")
text("only_time.csv", "time\n0\n1\n")
with open("not_gzip.csv.gz", "wb") as f:
    f.write(b"x,y\n1,2\n")
full = gzip.compress(b"x,y\n" + b"1,2\n" * 200, mtime=0)
with open("truncated.csv.gz", "wb") as f:
    f.write(full[: len(full) // 2])
with open("binary.bin", "wb") as f:
    f.write(bytes(range(256)) * 4)
# 16-bit stereo, header declares 8 frames, 5 frames (20 bytes) present.
with open("truncated.wav", "wb") as f:
    f.write(wav(1, 2, 8000, 16, struct.pack("<10h", *range(10)), declared=32))
with open("corrupt_fmt.wav", "wb") as f:
    f.write(b"RIFF" + struct.pack("<I", 20) + b"WAVEfmt " + struct.pack("<I", 8) + b"\x01\x00\x02\x00garb")
with open("zero_rate.wav", "wb") as f:
    f.write(wav(1, 1, 0, 16, struct.pack("<4h", 1, 2, 3, 4)))
with open("float64.wav", "wb") as f:
    f.write(wav(3, 1, 100, 64, struct.pack("<2d", 0.5, -0.5)))
with open("empty_data.wav", "wb") as f:
    f.write(wav(1, 1, 100, 16, b""))

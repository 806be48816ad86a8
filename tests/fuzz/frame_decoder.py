"""Coverage-guided fuzzing of the device frame decoder with atheris (libFuzzer).

    python tests/fuzz/frame_decoder.py [-runs=N] [-max_total_time=S] [CORPUS_DIR]

The input is split into reads of fuzzer-chosen sizes (a frame split across many reads, frames
glued together) and fed to one FrameDecoder. The properties:
- nothing raises, whatever the bytes;
- every samples frame that comes out was in the input, byte for byte, as a valid frame:
  re-encoding it gives bytes found in the stream (so no corrupted frame is ever passed on);
- the decoder's counters account for no more bytes than it was given.
A finding stops the run with the input saved as ``crash-*``; it then becomes a case in
tests/test_slipper_protocol.py. tests/test_fuzz_atheris.py runs this briefly in CI.
"""

from __future__ import annotations

import sys

import atheris

with atheris.instrument_imports():
    from bridge.protocols.slipper import (
        FrameDecoder,
        Identity,
        SampleFrame,
        encode_frame,
        encode_identity,
        encode_samples,
    )


def one_input(data: bytes) -> None:
    fdp = atheris.FuzzedDataProvider(data)
    cuts = fdp.ConsumeIntListInRange(4, 1, 48)
    stream = fdp.ConsumeBytes(fdp.remaining_bytes())
    dec = FrameDecoder()
    out = []
    i = k = 0
    while i < len(stream):
        n = cuts[k % len(cuts)]
        out += dec.feed(stream[i:i + n])
        i, k = i + n, k + 1
    for f in out:
        if isinstance(f, SampleFrame):
            assert len(f.values) == 8 and all(-(1 << 23) <= v < (1 << 23) for v in f.values)
            assert encode_samples(f.seq, f.values, f.faults, f.flags) in stream, f
        else:
            assert isinstance(f, Identity), f
    assert dec.stats.garbage_bytes <= len(stream)


def seeds() -> list[bytes]:
    """Valid traffic for the fuzzer to start from (it mutates towards the edges)."""
    sizes = bytes([4, 7, 13, 30])     # the provider takes integers from the end: read sizes
    frames = [encode_samples(s, [(-1) ** k * k * 100_000 for k in range(8)], s & 3, s & 1)
              for s in range(3)]
    return [b"".join(frames) + sizes,
            encode_identity() + frames[0] + b"\x00\xa5garbage" + frames[1] + sizes,
            encode_frame(0x10) + frames[2][:-1] + frames[0] + sizes]


if __name__ == "__main__":
    args = list(sys.argv)
    if not any(not a.startswith("-") for a in args[1:]):
        # no corpus folder given: start from the seeds, in a throw-away folder
        import tempfile
        from pathlib import Path

        corpus = Path(tempfile.mkdtemp(prefix="frame-corpus-"))
        for n, s in enumerate(seeds()):
            (corpus / f"seed{n}").write_bytes(s)
        args.append(str(corpus))
    atheris.Setup(args, one_input)
    atheris.Fuzz()

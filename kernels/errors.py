"""Device error words: one ``int32`` per launch group, bits OR-ed on the device by any thread that
meets the condition, read by the host once per frame (never a silent result).

The bits and what each means are defined once here (:class:`DeviceError`); :func:`decode` turns a
word into the messages the engines raise.
"""

import enum

import warp as wp

wp.set_module_options({"enable_backward": False})  # as every kernel module (tests/test_laws.py)


class DeviceError(enum.IntFlag):
    """Bits of a device error word, each with what it means for a run."""

    NAN = 1
    PENETRATION = 2
    ESCAPED = 4
    CAPACITY = 8


# the bits as Warp constants, for kernels
ERR_NAN = wp.constant(int(DeviceError.NAN))
ERR_PENETRATION = wp.constant(int(DeviceError.PENETRATION))
ERR_ESCAPED = wp.constant(int(DeviceError.ESCAPED))
ERR_CAPACITY = wp.constant(int(DeviceError.CAPACITY))


#: what each bit means, in general terms; an engine may word it for its own bodies (``decode``)
MEANING = {
    DeviceError.NAN: "a position, velocity or stress became NaN or infinite",
    DeviceError.PENETRATION: "a body penetrated a solid beyond the tolerance in one step",
    DeviceError.ESCAPED: "a body left the domain upward",
    DeviceError.CAPACITY: "a fixed-capacity array overflowed",
}


def decode(word: int, wording: dict | None = None) -> list[str]:
    """The meaning of every bit set in an error ``word``, in bit order: ``wording[bit]`` where the
    engine words it for its own bodies and remedies, else :data:`MEANING`; a bit no engine defines is
    reported by its value, never dropped."""
    wording = wording or {}
    out = []
    for bit in DeviceError:
        if word & bit:
            out.append(wording.get(bit, MEANING[bit]))
    unknown = int(word) & ~sum(int(b) for b in DeviceError)
    if unknown:
        out.append(f"unknown device error bits 0x{unknown:x}")
    return out

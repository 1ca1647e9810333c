"""candump ``-L`` text parsed a block at a time with numpy, for the batch replay (:mod:`drivers.can.batch`).

Lines of one length are taken as one 2-D byte array and checked column by column against a template made from
the first of them: the fixed characters (``(``, ``.``, ``)``, the spaces, ``#``, the channel, the direction), digits
in the time stamp, hex digits in the identifier and data. A block parses only when every one of its lines fits
its length's template; otherwise :func:`parse_block` returns None and the caller reads the block line by line
with :func:`drivers.can.logfiles.parse_candump_line`, which names and counts each bad line. So this parser only
has to be right on well-formed lines, where it gives the frames that function gives (a test checks them).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

_CAN_ERR_FLAG = 0x20000000
_HEX_VALUE = np.full(256, -1, dtype=np.int64)
for _c in b"0123456789":
    _HEX_VALUE[_c] = _c - 48
for _c in b"abcdef":
    _HEX_VALUE[_c] = _c - 87
for _c in b"ABCDEF":
    _HEX_VALUE[_c] = _c - 55
_IS_HEX = _HEX_VALUE >= 0
_IS_DIGIT = np.zeros(256, dtype=bool)
_IS_DIGIT[48:58] = True


@dataclass(frozen=True)
class Template:
    """Where the fields of a well-formed line of one length are (column numbers), and its fixed values."""

    length: int
    fixed_cols: np.ndarray  # columns that must equal fixed_vals: ( . ) spaces # channel direction
    fixed_vals: np.ndarray
    digit_cols: np.ndarray  # the time stamp's digits
    decimals: int  # of them after the point
    id_cols: np.ndarray
    data_cols: np.ndarray
    channel: str | int  # as parse_candump_line gives it
    is_rx: bool

    @property
    def extended(self) -> bool:
        return len(self.id_cols) > 3

    @property
    def dlc(self) -> int:
        return len(self.data_cols) // 2


def make_template(line: bytes) -> Template | None:
    """The template of ``line`` (no newline), or None when it is not a plain classic frame line."""
    fields = line.split(b" ")
    if len(fields) not in (3, 4) or not line.isascii():
        return None
    stamp, channel, frame = fields[0], fields[1], fields[2]
    direction = fields[3] if len(fields) == 4 else None
    if direction is not None and direction not in (b"R", b"T", b"r", b"t"):
        return None
    if len(stamp) < 4 or len(stamp) > 20 or stamp[:1] != b"(" or stamp[-1:] != b")":
        return None  # at most 17 digits (whole numbers below 2**53 are checked per block)
    digits = stamp[1:-1]
    if digits.count(b".") != 1 or digits[0:1] == b"." or digits[-1:] == b".":
        return None
    if not digits.replace(b".", b"").isdigit() or not channel or any(c in channel for c in b"\t\r\n\x0b\x0c"):
        return None
    can_id, sep, data = frame.partition(b"#")
    hexdigits = b"0123456789abcdefABCDEF"
    if not sep or len(can_id) not in (3, 8) or any(c not in hexdigits for c in can_id):
        return None
    if len(data) % 2 or len(data) > 16 or any(c not in hexdigits for c in data):
        return None  # FD (##), remote (R) and odd lengths are read line by line
    n = len(line)
    dot = 1 + digits.index(b".")
    close = len(stamp) - 1
    fixed = [0, dot, close, close + 1]
    ch0 = close + 2
    fixed += list(range(ch0, ch0 + len(channel)))
    sp2 = ch0 + len(channel)
    id0 = sp2 + 1
    hash_at = id0 + len(can_id)
    fixed += [sp2, hash_at]
    data0 = hash_at + 1
    if direction is not None:
        fixed += [data0 + len(data), n - 1]
    chan_text = channel.decode("ascii")
    return Template(
        length=n,
        fixed_cols=np.array(fixed, dtype=np.intp),
        fixed_vals=np.frombuffer(line, dtype=np.uint8)[fixed].copy(),
        digit_cols=np.array([c for c in range(1, close) if c != dot], dtype=np.intp),
        decimals=close - dot - 1,
        id_cols=np.arange(id0, hash_at, dtype=np.intp),
        data_cols=np.arange(data0, data0 + len(data), dtype=np.intp),
        channel=int(chan_text) if chan_text.isdigit() else chan_text,
        is_rx=direction in (None, b"R", b"r"),
    )


@dataclass
class Frames:
    """Frames as arrays, one entry per frame."""

    timestamp: np.ndarray  # float64, s
    arbitration_id: np.ndarray  # int64
    extended: np.ndarray  # bool
    is_error: np.ndarray  # bool: an error frame (CAN_ERR_FLAG on an extended id)
    dlc: np.ndarray  # int64: the number of data bytes
    data_le: np.ndarray  # uint64: the data bytes read as one little-endian integer (zero-padded to 8)


@dataclass
class Block(Frames):
    """The frames of a block of candump lines (every line is a frame), with where each line ends."""

    ends: np.ndarray  # byte offset just past each line's newline, in the block
    templates: list[Template]
    template_of: np.ndarray  # index into templates per line


def parse_block(buf: bytes, cache: dict[int, Template]) -> Block | None:
    """The frames of ``buf`` (whole lines, each ending in a newline), or None when a line does not fit.

    ``cache`` keeps the template of each line length between blocks.
    """
    a = np.frombuffer(buf, dtype=np.uint8)
    nl = np.flatnonzero(a == 10)
    n = len(nl)
    if n == 0 or nl[-1] != len(a) - 1:
        return None
    starts = np.empty(n, dtype=np.intp)
    starts[0] = 0
    starts[1:] = nl[:-1] + 1
    lens = nl - starts
    stamp = np.empty(n, dtype=np.float64)
    can_id = np.empty(n, dtype=np.int64)
    extended = np.empty(n, dtype=bool)
    dlc = np.empty(n, dtype=np.int64)
    data_le = np.zeros(n, dtype=np.uint64)
    template_of = np.empty(n, dtype=np.int64)
    templates: list[Template] = []
    one_length = bool((lens == lens[0]).all())  # the usual case: the block is one (n, length + 1) array
    for length in [int(lens[0])] if one_length else np.unique(lens).tolist():
        idx = np.arange(n) if one_length else np.flatnonzero(lens == length)
        tpl = cache.get(length)
        if tpl is None:
            first = int(starts[idx[0]])
            tpl = make_template(buf[first : first + length])
            if tpl is None:
                return None
            cache[length] = tpl
        rows = a.reshape(n, length + 1)[:, :length] if one_length else a[starts[idx, None] + np.arange(length)]
        if not (
            (rows[:, tpl.fixed_cols] == tpl.fixed_vals).all()
            and _IS_DIGIT[rows[:, tpl.digit_cols]].all()
            and _IS_HEX[rows[:, tpl.id_cols]].all()
            and _IS_HEX[rows[:, tpl.data_cols]].all()
        ):
            return None
        # the time stamp's digits as one integer over 10**decimals: below 2**53 both are exact doubles and the
        # division is correctly rounded, as float() of the text is: the same time stamps, bit for bit
        digits = rows[:, tpl.digit_cols].astype(np.int64) - 48
        whole = digits @ (10 ** np.arange(digits.shape[1] - 1, -1, -1, dtype=np.int64))
        if digits.shape[1] > 15 and (whole >= 1 << 53).any():
            return None
        stamp[idx] = whole / float(10**tpl.decimals)
        nib = _HEX_VALUE[rows[:, tpl.id_cols]]
        can_id[idx] = nib @ (16 ** np.arange(nib.shape[1] - 1, -1, -1, dtype=np.int64))
        k = tpl.dlc
        if k:
            nib = _HEX_VALUE[rows[:, tpl.data_cols]].reshape(len(idx), k, 2)
            data = np.zeros((len(idx), 8), dtype=np.uint8)
            data[:, :k] = nib[:, :, 0] * 16 + nib[:, :, 1]
            data_le[idx] = data.view("<u8").ravel()
        extended[idx] = tpl.extended
        dlc[idx] = k
        template_of[idx] = len(templates)
        templates.append(tpl)
    if not np.isfinite(stamp).all():
        return None
    is_error = extended & ((can_id & _CAN_ERR_FLAG) != 0)
    return Block(stamp, can_id & 0x1FFFFFFF, extended, is_error, dlc, data_le, nl + 1, templates, template_of)

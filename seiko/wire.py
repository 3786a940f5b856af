"""The zenoh-ext serialization format, and the schemas that drive a message's encoding,
decoding and validation from one declaration (``seiko.protocol`` declares the messages).

Encoding (what ``zenoh.ext.z_serialize`` writes and every zenoh-ext binding reads):
little-endian fixed-size scalars; strings and sequences as a LEB128 length then the elements;
tuples (messages, and the structs nested in them) as their fields back to back.

A ``Schema`` lists a dataclass's fields in wire order — each a ``Field`` with a wire type (``U8``,
``U32``, ``U64``, ``F64``, ``BOOL``, ``Code``: an enum as a u8, ``Str``, ``F64s``, ``List`` of any of
them, ``Tuple``, or a nested struct's schema) and the checks its value must pass (an exact size,
finite) — then the ``Rule`` s the whole must satisfy. ``Schema.bind`` compiles it once, at import,
into straight-line ``encode`` / ``decode`` / ``validate`` functions (one ``struct`` call per run
of fixed-size fields: as fast as hand-written code, the reason for generating it). Decoding
raises ``ProtocolError`` and nothing else, whatever the bytes.
"""

from __future__ import annotations

import dataclasses
import math
import operator
import struct
from collections.abc import Callable
from dataclasses import dataclass
from enum import Enum, IntEnum
from typing import Any

import numpy as np


MAX_STRING = 4096  # bytes of a string without a tighter limit
MAX_VALUES = 4096  # values of a list<f64> without a tighter limit
_F8 = np.dtype("<f8")  # the wire's doubles


class ProtocolError(ValueError):
    """A payload that cannot be decoded, or a message that fails validation."""


class UnknownCode(ProtocolError):
    """An enum code this build does not know (its message is labelled by the struct holding it)."""


def all_finite(values) -> bool:
    """Whether every value is finite. A message's arrays are short: up to a few dozen values,
    Python's float check of each is cheaper than numpy's per-call cost (0.5 against 1.9 µs at six)."""
    if type(values) is np.ndarray and values.ndim == 1 and values.shape[0] <= 32:
        return all(map(math.isfinite, values.tolist()))
    return bool(np.isfinite(values).all())


# --- encoding primitives (zenoh-ext serialization) ----------------------------------------------


class Writer:
    def __init__(self) -> None:
        self.buffer = bytearray()

    def varint(self, value: int) -> None:
        while value >= 0x80:
            self.buffer.append((value & 0x7F) | 0x80)
            value >>= 7
        self.buffer.append(value)

    def string(self, value: str) -> None:
        data = value.encode()
        self.varint(len(data))
        self.buffer += data

    def array(self, values) -> None:
        """A ``list[float64]``: length, then the raw little-endian doubles."""
        if type(values) is not np.ndarray or values.dtype is not _F8 or values.ndim != 1 or not values.flags.c_contiguous:
            values = np.ascontiguousarray(values, dtype=_F8).ravel()
        size = values.shape[0]
        if size < 0x80:
            self.buffer.append(size)
        else:
            self.varint(size)
        self.buffer += values.data  # its memory as is: no bytes object in between (not the array: numpy would add)

    def bytes(self) -> bytes:
        return bytes(self.buffer)


class Reader:
    """Reads a payload front to back. ``data`` is kept as ``bytes``: indexing gives a byte as an
    int and numpy and ``struct`` read straight out of it at an offset, so that no read makes a
    slice (a reference decodes 21 arrays and 27 lengths: the slices were half its cost)."""

    def __init__(self, data: bytes) -> None:
        self.data = data if type(data) is bytes else bytes(data)
        self.size = len(self.data)
        self.offset = 0

    def skip(self, size: int) -> int:
        """Move past ``size`` bytes; returns where they start."""
        start = self.offset
        end = start + size
        if size < 0 or end > self.size:
            raise ProtocolError(f"truncated payload: needed {size} bytes at offset {start}, have {self.size - start}")
        self.offset = end
        return start

    def take(self, size: int) -> bytes:
        start = self.skip(size)
        return self.data[start : self.offset]

    def varint(self) -> int:
        offset = self.offset
        if offset < self.size and (byte := self.data[offset]) < 0x80:  # lengths are almost all one byte
            self.offset = offset + 1
            return byte
        value, shift = 0, 0
        while True:
            byte = self.data[self.skip(1)]
            value |= (byte & 0x7F) << shift
            if byte < 0x80:
                return value
            shift += 7
            if shift > 63:
                raise ProtocolError("malformed length (varint longer than 64 bits)")

    def string(self, limit: int = MAX_STRING) -> str:
        size = self.varint()
        if size > limit:
            raise ProtocolError(f"string of {size} bytes exceeds {limit}")
        try:
            return self.take(size).decode()
        except UnicodeDecodeError:
            raise ProtocolError("string is not UTF-8") from None

    def array(self, limit: int = MAX_VALUES) -> np.ndarray:
        """A ``list[float64]`` as a read-only view of the payload (no copy)."""
        size = self.varint()
        if size > limit:
            raise ProtocolError(f"array of {size} values exceeds {limit}")
        return np.frombuffer(self.data, dtype="<f8", count=size, offset=self.skip(8 * size))

    def count(self, limit: int, noun: str = "entries") -> int:
        size = self.varint()
        if size > limit:
            raise ProtocolError(f"list of {size} {noun} exceeds {limit}")
        return size

    def done(self) -> None:
        if self.offset != self.size:
            raise ProtocolError(f"{self.size - self.offset} unexpected trailing bytes")


# --- wire types ---------------------------------------------------------------------------------


class WireType:
    """How one field's value goes on the wire; ``doc`` is the type as docs/protocol.md writes it.

    Fixed-size scalars have a ``struct`` code ``fmt`` (a run of consecutive fixed-size fields is
    packed and unpacked as one struct) and the conversions they need either way (None: none).
    ``size``: the exact number of values validation requires (``F64s``), if any. A type read by
    one of the ``Reader``'s own methods names it, ``primitive``, and gives its ``limit``: the
    generated decoders call that method directly, and so does ``read``.
    """

    doc: str
    fmt: str | None = None
    to_wire: Callable[[Any], Any] | None = None
    from_wire: Callable[[Any], Any] | None = None
    size: int | None = None
    primitive: str | None = None
    limit: int | None = None

    def write(self, w: Writer, value: Any) -> None:
        raise NotImplementedError

    def read(self, r: Reader) -> Any:
        if self.primitive is None:
            raise NotImplementedError
        return getattr(r, self.primitive)(self.limit)


class Scalar(WireType):
    def __init__(self, doc: str, fmt: str, to_wire: Callable | None = None, from_wire: Callable | None = None) -> None:
        self.doc, self.fmt, self.to_wire, self.from_wire = doc, fmt, to_wire, from_wire
        self.struct = struct.Struct("<" + fmt)

    def write(self, w: Writer, value: Any) -> None:
        w.buffer += self.struct.pack(value if self.to_wire is None else self.to_wire(value))

    def read(self, r: Reader) -> Any:
        (value,) = self.struct.unpack_from(r.data, r.skip(self.struct.size))
        return value if self.from_wire is None else self.from_wire(value)


def _boolean(byte: int) -> bool:
    if byte > 1:
        raise ProtocolError(f"malformed bool {byte}")
    return byte == 1


U8 = Scalar("u8", "B")
U32 = Scalar("u32", "I")
U64 = Scalar("u64", "Q")
F64 = Scalar("f64", "d")
BOOL = Scalar("bool", "B", operator.truth, _boolean)  # one byte, 0 or 1
# The header's first byte, checked first: a newer schema may have kinds this build does not know.


class Code(Scalar):
    """An enum as a u8: an IntEnum's value, or the ``code`` of a ``seiko.contact.CodedEnum``.
    ``what`` names it in the error for an unknown code."""

    def __init__(self, enum: type[Enum], what: str) -> None:
        to_wire = None if issubclass(enum, int) else operator.attrgetter("code")
        super().__init__("u8", "B", to_wire, self.member)
        self.what = what
        self.members = {(int(m) if to_wire is None else m.code): m for m in enum}

    def member(self, code: int) -> Enum:
        try:
            return self.members[code]
        except KeyError:
            raise UnknownCode(f"unknown {self.what} {code}") from None


class Str(WireType):
    """``str``: a LEB128 length in bytes, then UTF-8; at most ``limit`` bytes."""

    def __init__(self, limit: int = MAX_STRING) -> None:
        self.limit = limit
        self.doc = "str" if limit == MAX_STRING else f"str (≤ {limit})"

    write = staticmethod(Writer.string)  # the primitive itself: one call less per field
    primitive = "string"


class F64s(WireType):
    """``list<f64>``: a count, then the raw doubles; decoded as a read-only view of the payload.

    ``size``: the exact count validation requires; ``limit``: the most a decoder reads (the
    size, unless a looser limit lets the error say how many values came)."""

    def __init__(self, size: int | None = None, limit: int | None = None) -> None:
        self.size = size
        self.limit = limit or size or MAX_VALUES
        self.doc = f"list<f64> ({size})" if size else f"list<f64> (≤ {limit})" if limit else "list<f64>"

    write = staticmethod(Writer.array)  # the primitive itself: one call less per field
    primitive = "array"


class Tuple(WireType):
    """A tuple of values of the given types, back to back (a Python tuple)."""

    def __init__(self, *items: WireType) -> None:
        self.items = items
        self.doc = "(" + ", ".join(item.doc for item in items) + ")"

    def write(self, w: Writer, value: tuple) -> None:
        for item, element in zip(self.items, value, strict=True):
            item.write(w, element)

    def read(self, r: Reader) -> tuple:
        return tuple(item.read(r) for item in self.items)


class List(WireType):
    """``list<T>``: a LEB128 count, then the elements; at most ``limit`` of them."""

    def __init__(self, item: WireType, limit: int) -> None:
        self.item, self.limit = item, limit
        self.noun = "strings" if isinstance(item, Str) else "entries"
        self.doc = f"list<{item.doc}> (≤ {limit})"

    def write(self, w: Writer, values: list) -> None:
        w.varint(len(values))
        write = self.item.write
        for value in values:
            write(w, value)

    def read(self, r: Reader) -> list:
        read = self.item.read
        return [read(r) for _ in range(r.count(self.limit, self.noun))]


@dataclass(frozen=True)
class Field:
    """One field on the wire: the dataclass attribute ``name``, its wire type and its checks.

    ``finite``: every value must be finite (also: ``wire.size``, an exact count). ``error``: the
    message of a failed check (``{value}``: the value) instead of the default, which names the
    field after the schema's label.
    """

    name: str
    wire: WireType
    finite: bool = False
    error: str | None = None


@dataclass(frozen=True)
class Rule:
    """A condition the whole struct or message must satisfy, checked after its fields:
    ``holds(m)``, else ``error`` (a message, or a function of ``m`` giving it)."""

    holds: Callable[[Any], bool]
    error: str | Callable[[Any], str]

    def message(self, value: Any) -> str:
        return self.error(value) if callable(self.error) else self.error


class Schema(WireType):
    """A dataclass on the wire: its fields back to back (a zenoh-ext tuple), in wire order.

    ``rules``: checked after the field checks, in order. ``label``: prefixes the schema's own
    errors (unknown codes, failed field checks), formatted with the fields (``"{name}: "``: the
    effector an entry is about). ``bind`` compiles the schema for its class (see ``_Source``).
    """

    def __init__(self, *fields: Field, rules: tuple[Rule, ...] = (), label: str = "") -> None:
        self.fields, self.rules, self.label = fields, rules, label
        self.names = [f.name for f in fields]

    def bind(self, cls: type, kind: IntEnum | None = None, header: tuple[Callable, Callable] | None = None) -> None:
        """Compile ``write``, ``read`` and ``validate`` for ``cls`` (its fields: this schema's, in
        any order; a message's after its header) and give ``cls`` its ``validate`` method — and a
        message (``kind``, with the ``header``'s ``(write, read)``) its ``encode`` and
        staticmethod ``decode``."""
        leading = [] if kind is None else ["header"]
        attributes = [f.name for f in dataclasses.fields(cls)]
        if sorted(attributes) != sorted(leading + self.names) or attributes[: len(leading)] != leading:
            raise TypeError(f"{cls.__name__}: the schema's fields {self.names} are not the dataclass's {attributes}")
        self.cls, self.doc = cls, cls.__name__
        self.validate = cls.validate = self._validator()
        build = f"_cls({', '.join(attributes)})"
        if kind is None:
            self.write = _Source(cls, "write(_w, _m)").write_fields(self).function()
            self.read = _Source(cls, "read(_r)", _cls=cls).read_fields(self).returns(build).function()
            return
        write_header, read_header = header
        encode = _Source(cls, "encode(_m)", _Writer=Writer, _write_header=write_header)
        encode.line("_w = _Writer()").line("_write_header(_w, _m.header)")
        cls.encode = encode.write_fields(self).returns("_w.bytes()").function()
        decode = _Source(cls, "decode(_payload)", _cls=cls, _Reader=Reader, _read_header=read_header, _kind=kind,
                         _expected=f"expected a {kind.name} message, got ")
        decode.line("_r = _Reader(_payload)").line("header = _read_header(_r)")
        decode.line("if header.kind is not _kind:").line("    raise _ProtocolError(_expected + header.kind.name)")
        decode.read_fields(self).line("_r.done()").line(f"_message = {build}")
        if self.checked:
            decode.line(f"{decode.name('validate', self.validate)}(_message)")
        cls.decode = staticmethod(decode.returns("_message").function())

    def _validator(self) -> Callable[[Any], None]:
        """The field checks in wire order (size, then finite; a nested list's elements their own
        checks and rules), then the rules."""
        source = _Source(self.cls, "validate(_m)", _error=self._field_error, _all_finite=all_finite, _finite=math.isfinite)
        for f in self.fields:
            if f.wire.size is not None:
                source.line(f"if len(_m.{f.name}) != {f.wire.size}:")
                source.line(f"    raise _error({source.name('field', f)}, _m, 'size')")
            if f.finite:
                test = f"_finite(_m.{f.name})" if f.wire.fmt is not None else f"_all_finite(_m.{f.name})"
                source.line(f"if not {test}:").line(f"    raise _error({source.name('field', f)}, _m, 'finite')")
            item = getattr(f.wire, "item", None)
            if isinstance(item, Schema) and item.checked:
                source.line(f"for _element in _m.{f.name}:").line(f"    {source.name('validate', item.validate)}(_element)")
        for rule in self.rules:
            source.line(f"if not {source.name('holds', rule.holds)}(_m):")
            source.line(f"    raise _ProtocolError({source.name('rule', rule)}.message(_m))")
        self.checked = len(source.lines) > 1
        return (source if self.checked else source.line("pass")).function()

    def _field_error(self, f: Field, owner: Any, check: str) -> ProtocolError:
        value = getattr(owner, f.name)
        if f.error is not None:
            return ProtocolError(f.error.format(value=value))
        problem = f"must have {f.wire.size} values, got {len(value)}" if check == "size" else "is not finite"
        return ProtocolError(f"{self.label.format_map(vars(owner))}{f.name} {problem}")


class _Source:
    """The source of one function compiled from a schema: straight-line code, what one would write
    by hand (one ``struct`` pack or unpack per run of fixed-size fields, one call per other field),
    so that the generic schema costs no more per message than hand-written encoders did.

    Fields are locals named after them (``_``-prefixed names are the generator's); ``names`` are
    the objects the code refers to."""

    def __init__(self, owner: type, signature: str, **names: Any) -> None:
        self.owner, self.signature = owner, signature
        self.names: dict[str, Any] = {"_ProtocolError": ProtocolError, "_UnknownCode": UnknownCode, **names}
        self.lines: list[str] = [f"def {signature}:"]

    def name(self, prefix: str, value: Any) -> str:
        """A name for ``value`` in the generated code."""
        key = f"_{prefix}{len(self.names)}"
        self.names[key] = value
        return key

    def line(self, text: str) -> _Source:
        self.lines.append("    " + text)
        return self

    def returns(self, expression: str) -> _Source:
        return self.line(f"return {expression}")

    def write_fields(self, schema: Schema) -> _Source:
        self.line("_b = _w.buffer")
        for run in _runs(schema.fields):
            if run[0].wire.fmt is None:
                self.line(f"{self.name('write_' + run[0].name, run[0].wire.write)}(_w, _m.{run[0].name})")
                continue
            values = []
            for f in run:
                convert = f.wire.to_wire
                values.append(f"_m.{f.name}" if convert is None else f"{self.name('to_wire', convert)}(_m.{f.name})")
            pack = self.name("pack", struct.Struct("<" + "".join(f.wire.fmt for f in run)).pack)
            self.line(f"_b += {pack}({', '.join(values)})")
        return self

    def read_fields(self, schema: Schema) -> _Source:
        body = []
        for run in _runs(schema.fields):
            wire = run[0].wire
            if wire.primitive is not None:  # the reader's own method: one call less per field
                body.append(f"{run[0].name} = _r.{wire.primitive}({wire.limit})")
                continue
            if wire.fmt is None:
                body.append(f"{run[0].name} = {self.name('read_' + run[0].name, wire.read)}(_r)")
                continue
            packer = struct.Struct("<" + "".join(f.wire.fmt for f in run))
            unpack = self.name("unpack", packer.unpack_from)
            body.append(f"{''.join(f.name + ', ' for f in run)}= {unpack}(_r.data, _r.skip({packer.size}))")
            body += [f"{f.name} = {self.name('from_wire', f.wire.from_wire)}({f.name})" for f in run if f.wire.from_wire]
        if not (schema.label and any(isinstance(f.wire, Code) for f in schema.fields)):
            for text in body:
                self.line(text)
            return self
        # An unknown code says which entry it is in: the label, formatted with the fields read so far.
        self.line("try:")
        for text in body:
            self.line("    " + text)
        self.names["_label"] = schema.label
        self.line("except _UnknownCode as _unknown:")
        return self.line("    raise _ProtocolError(_label.format_map(locals()) + str(_unknown)) from None")

    def function(self) -> Callable:
        exec(compile("\n".join(self.lines), f"<{self.owner.__name__}.SCHEMA {self.signature}>", "exec"), self.names)  # noqa: S102 - our own source
        return self.names[self.signature.split("(")[0]]


def _runs(fields: tuple[Field, ...]) -> list[list[Field]]:
    """The fields in wire order, grouped: each run of fixed-size fields, each other field alone."""
    runs: list[list[Field]] = []
    for f in fields:
        if f.wire.fmt is not None and runs and runs[-1][0].wire.fmt is not None:
            runs[-1].append(f)
        else:
            runs.append([f])
    return runs


def wire_struct(cls: type) -> type:
    """Compile the ``SCHEMA`` of a struct nested in messages (and of the header)."""
    cls.SCHEMA.bind(cls)
    return cls

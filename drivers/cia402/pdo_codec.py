"""PDO payloads as values and back: a pure codec over a PDO mapping (no I/O).

A mapping entry (objects 0x1600/0x1A00 sub 1..n) is ``index << 16 | subindex << 8 | bit length``.
``PdoLayout.from_entries`` checks a mapping against the object types it must carry (byte-aligned
integers, 8 bytes at most) and then decodes and encodes frames with one precompiled ``struct``; a frame
of the wrong length raises ``PdoFrameError`` and nothing else.
"""

from __future__ import annotations

import struct
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

MAX_PDO_BYTES = 8

# (struct code, bits) of the integer types PDOs here carry, by CiA 301 data type number.
INTEGER_TYPES: dict[int, tuple[str, int]] = {
    0x02: ("b", 8),  # INTEGER8
    0x03: ("h", 16),  # INTEGER16
    0x04: ("i", 32),  # INTEGER32
    0x05: ("B", 8),  # UNSIGNED8
    0x06: ("H", 16),  # UNSIGNED16
    0x07: ("I", 32),  # UNSIGNED32
}


class PdoFrameError(ValueError):
    """A PDO frame does not fit its mapping (wrong length)."""


class PdoMappingError(ValueError):
    """A PDO mapping cannot carry what it must (missing object, odd size, too long)."""


@dataclass(frozen=True)
class PdoLayout:
    """Where each mapped object sits in one PDO. ``indices`` in frame order; ``length_bytes`` exact."""

    indices: tuple[int, ...]
    length_bytes: int
    _struct: struct.Struct

    @classmethod
    def from_entries(
        cls,
        entries: Sequence[int],
        data_types: Mapping[int, int],
        required: Sequence[int],
        name: str,
    ) -> PdoLayout:
        """Build the layout of mapping ``entries``; ``data_types`` maps an object index to its CiA 301
        data type; every index in ``required`` must be mapped. ``name`` names the PDO in errors."""
        codes = "<"
        indices: list[int] = []
        for entry in entries:
            index, subindex, bits = entry >> 16, (entry >> 8) & 0xFF, entry & 0xFF
            if index == 0 and bits == 0:
                continue
            data_type = data_types.get(index)
            if data_type not in INTEGER_TYPES or subindex != 0:
                raise PdoMappingError(f"{name} maps 0x{index:04X}:{subindex:02X}, which it cannot carry")
            code, type_bits = INTEGER_TYPES[data_type]
            if bits != type_bits:
                raise PdoMappingError(
                    f"{name} maps 0x{index:04X} with {bits} bits; the object has {type_bits}"
                )
            codes += code
            indices.append(index)
        layout = struct.Struct(codes)
        if layout.size > MAX_PDO_BYTES:
            raise PdoMappingError(f"{name} maps {layout.size} bytes; a PDO carries {MAX_PDO_BYTES}")
        missing = [f"0x{i:04X}" for i in required if i not in indices]
        if missing:
            raise PdoMappingError(f"{name} does not map {', '.join(missing)}")
        return cls(tuple(indices), layout.size, layout)

    def decode(self, data: bytes | bytearray) -> tuple[int, ...]:
        """The mapped values in frame order. Raises ``PdoFrameError`` for a frame of another length."""
        if len(data) != self.length_bytes:
            raise PdoFrameError(f"{len(data)}-byte frame for a {self.length_bytes}-byte PDO")
        return self._struct.unpack(data)

    def encode(self, values: Mapping[int, int]) -> bytes:
        """The frame carrying ``values`` (by object index; every mapped index must be given).
        Raises ``PdoFrameError`` for a value its object type cannot hold."""
        try:
            return self._struct.pack(*(values[i] for i in self.indices))
        except struct.error as exc:
            raise PdoFrameError(f"value out of range for the PDO: {exc}") from None

    def position(self, index: int) -> int:
        """The position of object ``index`` in ``decode``'s tuple."""
        return self.indices.index(index)

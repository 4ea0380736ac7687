"""A shared library's sanity check before dlopen.

The dynamic loader maps a library's segments straight from the file: a library cut short (a
truncated download, a disk full while unzipping) maps pages past the end of the file, and the
first touch of one is a SIGBUS that kills the process. Checking the ELF header, the program
headers (every loaded segment inside the file) and the section table (inside the file, every
section with contents inside it too) turns that into an FMUError. It reads headers only, a few
kilobytes whatever the library's size.
"""
from __future__ import annotations

import platform
import struct
import sys
from pathlib import Path

from mdo.errors import FMUError

_ELF_MAGIC = b"\x7fELF"
_MACHINES = {"x86_64": 62, "amd64": 62, "aarch64": 183, "arm64": 183, "i386": 3, "i686": 3, "ppc64le": 21,
             "riscv64": 243}
_PT_LOAD, _SHT_NOBITS = 1, 8
_MACHO_MAGICS = {b"\xcf\xfa\xed\xfe", b"\xce\xfa\xed\xfe", b"\xca\xfe\xba\xbe", b"\xfe\xed\xfa\xcf",
                 b"\xfe\xed\xfa\xce"}


def check_shared_library(lib: Path, fmu: Path, member: str) -> None:
    """Raise FMUError (naming the FMU and the member) unless lib looks loadable on this system."""
    try:
        size = lib.stat().st_size
        with open(lib, "rb") as fh:
            head = fh.read(64)
            if sys.platform.startswith("linux"):
                _check_elf(fh, head, size, fmu, member)
            elif sys.platform == "darwin" and head[:4] not in _MACHO_MAGICS:
                raise FMUError(f"{member} is not a Mach-O library", file=str(fmu))
    except OSError as exc:
        raise FMUError(f"cannot read {member}: {exc}", file=str(fmu)) from None


def _check_elf(fh, head: bytes, size: int, fmu: Path, member: str) -> None:
    def bad(what: str) -> FMUError:
        return FMUError(f"{member} is not a loadable library: {what} ({size} bytes)", file=str(fmu))

    if len(head) < 16 or head[:4] != _ELF_MAGIC:
        raise bad("no ELF header")
    cls, data = head[4], head[5]
    if cls not in (1, 2) or data not in (1, 2):
        raise bad(f"unknown ELF class {cls} or byte order {data}")
    is64 = cls == 2
    if (8 if is64 else 4) != struct.calcsize("P"):
        raise bad(f"a {32 if cls == 1 else 64}-bit library in a {struct.calcsize('P') * 8}-bit process")
    end = "<" if data == 1 else ">"
    if end != ("<" if sys.byteorder == "little" else ">"):
        raise bad("the byte order of another machine")
    fmt = end + ("HHIQQQIHHHHHH" if is64 else "HHIIIIIHHHHHH")
    need = 16 + struct.calcsize(fmt)
    if len(head) < need:
        raise bad("the ELF header is cut short")
    (e_type, machine, _ver, _entry, phoff, shoff, _flags, _ehsize, phentsize, phnum, shentsize, shnum,
     _shstrndx) = struct.unpack(fmt, head[16:need])
    if e_type != 3:  # ET_DYN
        raise bad(f"ELF type {e_type}, not a shared object")
    expected = _MACHINES.get(platform.machine().lower())
    if expected is not None and machine != expected:
        raise bad(f"built for ELF machine {machine}, this machine is {platform.machine()}")
    ph_fmt = end + ("IIQQQQQQ" if is64 else "IIIIIIII")
    sh_fmt = end + ("IIQQQQIIQQ" if is64 else "IIIIIIIIII")
    if phnum == 0 or phentsize < struct.calcsize(ph_fmt) or phoff + phnum * phentsize > size:
        raise bad(f"the program headers ({phnum} at offset {phoff}) do not lie within the file")
    if shnum == 0 or shentsize < struct.calcsize(sh_fmt) or shoff + shnum * shentsize > size:
        raise bad(f"the section table ({shnum} entries at offset {shoff}) does not lie within the file")
    # Entries whose contents are read from the file: loaded segments, and every section but NOBITS.
    tables = (("segment", phoff, phnum, phentsize, ph_fmt, (2, 5) if is64 else (1, 4), 0, lambda t: t == _PT_LOAD),
              ("section", shoff, shnum, shentsize, sh_fmt, (4, 5), 1, lambda t: t != _SHT_NOBITS))
    for kind, off, num, entsize, ent_fmt, (i_off, i_size), i_type, in_file in tables:
        fh.seek(off)
        table = fh.read(num * entsize)
        for k in range(num):
            f = struct.unpack_from(ent_fmt, table, k * entsize)
            if in_file(f[i_type]) and f[i_off] + f[i_size] > size:
                raise bad(f"{kind} {k} ends at byte {f[i_off] + f[i_size]}, past the end of the file")

#!/usr/bin/env python3
"""Makes an ELF64 shared object built against glibc 2.38 load on Debian 12's glibc 2.36, for
ci/sync-validation only: the C23 `__isoc23_strto*` functions it needs lose their symbol version
(a preloaded shim defines them), and its need of version GLIBC_2.38 is marked weak
(VER_FLG_WEAK), which glibc's loader then only warns about. Fails if the object needs anything
else of glibc 2.37 or later.

Usage: syncval-loadable.py FILE.so (edited in place)."""
import struct
import sys

SHIMMED = {"__isoc23_strtol", "__isoc23_strtoll", "__isoc23_strtoul", "__isoc23_strtoull"}
SHT_DYNSYM, SHT_GNU_VERSYM, SHT_GNU_VERNEED = 11, 0x6FFFFFFF, 0x6FFFFFFE
VER_FLG_WEAK = 2

path = sys.argv[1]
b = bytearray(open(path, "rb").read())
if b[:4] != b"\x7fELF" or b[4] != 2 or b[5] != 1:
    sys.exit(f"{path}: not a little-endian ELF64 object")
shoff, = struct.unpack_from("<Q", b, 0x28)
shentsize, shnum = struct.unpack_from("<HH", b, 0x3A)
# (name, type, flags, addr, offset, size, link, info, addralign, entsize)
secs = [struct.unpack_from("<IIQQQQIIQQ", b, shoff + i * shentsize) for i in range(shnum)]


def section(kind):
    found = [s for s in secs if s[1] == kind]
    if not found:
        sys.exit(f"{path}: no section of type {kind:#x}")
    return found[0]


def cstr(strtab, off):
    o = strtab[4] + off
    return bytes(b[o:b.index(0, o)]).decode()


dynsym, versym, verneed = section(SHT_DYNSYM), section(SHT_GNU_VERSYM), section(SHT_GNU_VERNEED)
dynstr = secs[dynsym[6]]

# Version indices that name glibc 2.37 or later, from the version needs; GLIBC_2.38 made weak.
late = {}
off = verneed[4]
while True:
    _, cnt, _, aux, nxt = struct.unpack_from("<HHIII", b, off)
    a = off + aux
    for _ in range(cnt):
        _, flags, other, name, anext = struct.unpack_from("<IHHII", b, a)
        v = cstr(dynstr, name)
        if v.startswith("GLIBC_2.") and int(v.split(".")[1]) >= 37:
            late[other] = v
            if v == "GLIBC_2.38":
                struct.pack_into("<H", b, a + 4, flags | VER_FLG_WEAK)
        a += anext
    if nxt == 0:
        break
    off += nxt

# Symbols bound to those versions: the shimmed ones become unversioned; any other is an error.
count = dynsym[5] // 24
cleared = 0
for i in range(count):
    name_off, = struct.unpack_from("<I", b, dynsym[4] + 24 * i)
    ver, = struct.unpack_from("<H", b, versym[4] + 2 * i)
    if (ver & 0x7FFF) in late:
        name = cstr(dynstr, name_off)
        if name not in SHIMMED:
            sys.exit(f"{path}: needs {name}@{late[ver & 0x7FFF]}, which no shim provides")
        struct.pack_into("<H", b, versym[4] + 2 * i, 1)  # VER_NDX_GLOBAL
        cleared += 1
open(path, "wb").write(b)
print(f"{path}: {cleared} symbols shimmed, GLIBC_2.38 need weak")

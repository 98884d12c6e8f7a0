#!/usr/bin/env python3
"""Registers and spills per thread of the two pair-loop kernels, for a CUDA architecture, without a GPU.

    python -m benchmarks.registers                                  # every variant, sm_90, lanes 1
    python -m benchmarks.registers --variants riemann_sigma+test1 --lanes 1 8 --max-registers 0 168 128

Warp's NVRTC (shipped with the wheel; no driver needed) compiles each kernel to a cubin, whose
``.nv.info`` attributes give the registers per thread (EIATTR_REGCOUNT) and the local-memory
frame (EIATTR_FRAME_SIZE, the spills). With blocks of B threads (``LoopBuild.block_dim``: 128,
or 32 at 32 lanes) a multiprocessor of 64 K registers holds floor(65536 / (B regs)) blocks
(registers counted in steps of 8, 32 blocks at most): the table's "warps/SM" column (at most 64). Occupancy is what the registers allow; shared memory and the 32-block limit
are not counted (the pair loops of one thread per particle use no shared memory).

With ``--cuobjdump PATH`` (CUDA's disassembler; without a CUDA toolkit, ``pip install
nvidia-cuda-cuobjdump`` puts one in site-packages/nvidia/cu13/bin) the table also gives the SASS
instructions of each pass's pair loop: the body of the innermost loop that loads from memory (the
list walk), counted statically, slow paths of division and square root included (so an upper bound
on what runs: the slow paths are rarely taken).
"""

from __future__ import annotations

import argparse
import re
import struct
import subprocess
import tempfile
from pathlib import Path

import warp as wp

from benchmarks.common import variant_arg, variant_scheme
from warpsph.engine.rates import can_renormalise, rates_kernel
from warpsph.engine.loops import LANE_OPTIONS, LoopBuild
from warpsph.engine.renormalisation import renormalise_kernel
from warpsph.schemes.base import MUSCL_OPTIONS

EIATTR = {0x2F: "registers", 0x11: "frame_bytes"}  #: EIATTR_REGCOUNT, EIATTR_FRAME_SIZE (value: symbol, count)
REGISTERS_PER_SM = 65536


def cubin_attributes(path: Path) -> dict:
    """{registers, frame_bytes} of the one kernel in a cubin (its ELF ``.nv.info`` sections). The
    pair loops are built without adjoints (`LoopBuild.kernel_options`), so their cubin holds the
    forward kernel alone; a module with adjoints would hold two, and the last count read wins."""
    d = path.read_bytes()
    if d[:4] != b"\x7fELF":
        raise ValueError(f"{path} is not an ELF cubin")
    shoff, = struct.unpack_from("<Q", d, 0x28)
    shentsize, shnum, shstrndx = struct.unpack_from("<HHH", d, 0x3A)
    sections = [struct.unpack_from("<IIQQQQIIQQ", d, shoff + k * shentsize) for k in range(shnum)]
    names = sections[shstrndx][4]
    out = {}
    for sec in sections:
        name = d[names + sec[0]:d.index(b"\0", names + sec[0])].decode()
        if not name.startswith(".nv.info"):
            continue
        p, end = sec[4], sec[4] + sec[5]
        while p < end:
            fmt, attr = d[p], d[p + 1]
            if fmt == 0x04:  # EIFMT_SVAL: a 16-bit size, then the value
                size, = struct.unpack_from("<H", d, p + 2)
                if attr in EIATTR and size == 8:
                    out[EIATTR[attr]] = struct.unpack_from("<II", d, p + 4)[1]
                p += 4 + size
            else:  # EIFMT_NVAL / EIFMT_HVAL: 4 bytes
                p += 4
    out.setdefault("frame_bytes", 0)
    return out


SASS_LINE = re.compile(r"/\*([0-9a-f]{4,})\*/\s+(?:@!?U?P\w+\s+)?([A-Z0-9_.]+)([^;]*);")


def loop_instructions(sass: str) -> int:
    """SASS instructions in the innermost loop of ``sass`` (cuobjdump -sass of one kernel) that
    holds at least four global loads: the span from a backward branch's target to the branch. The
    grid-stride loop around the whole kernel and the slow-path subroutines are not it."""
    ins = [(int(m.group(1), 16), m.group(2), m.group(3)) for m in map(SASS_LINE.search, sass.splitlines()) if m]
    loops = []
    for at, op, args in ins:
        if op == "BRA":
            target = int(args.split()[-1], 16)
            body = [o for a, o, _ in ins if target <= a <= at]
            if target < at and sum(o.startswith("LDG") for o in body) >= 4:
                loops.append(len(body))
    if not loops:
        raise ValueError("no pair loop found in the SASS")
    return min(loops)


def kernel_attributes(kernel, block_dim: int, arch: int, workdir: Path, cuobjdump: str | None = None) -> dict:
    kernel.module.options["block_dim"] = block_dim
    paths = wp.compile_aot_module(kernel.module, arch=arch, module_dir=workdir / kernel.key, use_ptx=False)
    out = cubin_attributes(Path(paths[0]))
    if cuobjdump:
        sass = subprocess.run([cuobjdump, "-sass", str(paths[0])], capture_output=True, text=True, check=True).stdout
        out["loop"] = loop_instructions(sass)
    return out


def main(argv=None):
    variants = [s if m == "none" else f"{s}+{m}" for s, ms in MUSCL_OPTIONS.items() if s != "plain" for m in ms]
    p = argparse.ArgumentParser(prog="python -m benchmarks.registers", description=__doc__.splitlines()[0])
    p.add_argument("--variants", type=variant_arg, nargs="+", default=variants)
    p.add_argument("--lanes", type=int, choices=LANE_OPTIONS, nargs="+", default=[1])
    p.add_argument("--max-registers", type=int, nargs="+", default=[0], help="register caps in 16..255; 0: the compiler's choice")
    p.add_argument("--fast-math", action="store_true")
    p.add_argument("--one-material", action="store_true",
                   help="build the loops of a one-material model (LoopBuild.one_material, as the Solver does for one)")
    p.add_argument("--previous-step", action="store_true",
                   help="also the rates pass that renormalises (midpoint_gradients = previous_step), row 'rates1', "
                   "for the variants it serves")
    p.add_argument("--arch", type=int, default=90, help="compute capability x 10 (default 90: H100/H200)")
    p.add_argument("--cuobjdump", help="path of cuobjdump: adds the SASS instructions of each pair loop")
    args = p.parse_args(argv)
    if any(c and not 16 <= c <= 255 for c in args.max_registers):
        p.error("--max-registers: each cap is 0 (none) or in 16..255")
    wp.config.quiet = True
    wp.init()
    print(f"sm_{args.arch}, blocks of LoopBuild.block_dim threads (128; 32 at 32 lanes), warp {wp.__version__}"
          + (", fast math" if args.fast_math else "") + (", one material" if args.one_material else ""))
    print(f"{'variant':36s} {'lanes':>5s} {'cap':>4s} {'pass':7s} {'regs':>5s} {'spill B':>8s} {'warps/SM':>9s}"
          + (f" {'loop SASS':>9s}" if args.cuobjdump else ""))
    with tempfile.TemporaryDirectory() as tmp:
        for label in args.variants:
            scheme = variant_scheme(label)
            for lanes in args.lanes:
                for cap in args.max_registers:
                    build = LoopBuild(lanes, args.fast_math, cap or None, args.one_material)
                    kernels = [("renorm", renormalise_kernel(scheme, build)), ("rates", rates_kernel(scheme, build, True))]
                    if args.previous_step and can_renormalise(scheme):
                        kernels.append(("rates1", rates_kernel(scheme, build, True, renormalises=True)))
                    for name, k in kernels:
                        a = kernel_attributes(k, build.block_dim, args.arch, Path(tmp), args.cuobjdump)
                        allocated = -(-a["registers"] // 8) * 8  # registers are allocated 8 at a time per thread
                        blocks = min(32, REGISTERS_PER_SM // (allocated * build.block_dim))  # 32 blocks/SM at most
                        print(f"{label:36s} {lanes:5d} {cap or '-':>4} {name:7s} {a['registers']:5d} {a['frame_bytes']:8d} "
                              f"{min(64, blocks * build.block_dim // 32):9d}" + (f" {a['loop']:9d}" if "loop" in a else ""),
                              flush=True)


if __name__ == "__main__":
    main()

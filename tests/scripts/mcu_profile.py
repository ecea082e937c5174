#!/usr/bin/env python3
"""Where the MCU image's instructions go, by function and by source line (docs/profile.md).

Runs `host-sim pil` with QEMU logging every translated block and every block it executes
(`-d exec,nochain,in_asm`; -icount keeps the guest's instruction stream the audit counts), counts
each guest instruction's executions, and attributes them with llvm-symbolizer through the image's
debug information (inlined frames included). Counts are per call of the function asked for.

Usage:
  tests/scripts/mcu_profile.py [--function SUBSTRING] [--top N] -- [host-sim pil options]
  e.g. tests/scripts/mcu_profile.py --function wbc::ik::Ik::step -- --lookahead 2 --impulse 48 --after 0.2

Needs: llvm-symbolizer (Debian `llvm`), QEMU from .ci/install-qemu, and a built host-sim
(cargo build --release -p host-sim). The log is ~1.3 GB for 0.2 s after the push; it goes to a
temporary directory and is removed.
"""
import argparse
import collections
import os
import re
import shutil
import subprocess
import sys
import tempfile

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))


def instruction_counts(log):
    """{guest pc: executions} from a QEMU exec/in_asm log.

    A block's instructions are listed when it is translated ("IN:" and one "0x...:" line per
    instruction); the next "Trace" line is that block's first execution and names its host
    address, which later "Trace" lines repeat. A host address reused after a flush is rebound.
    """
    blocks, execs, counts = {}, collections.Counter(), collections.Counter()
    pending = building = None

    def settle(host):
        n = execs.pop(host, 0)
        for pc in blocks.get(host, ()):
            counts[pc] += n

    with open(log, "rb") as f:
        for line in f:
            c = line[:1]
            if c == b"T":
                host = line.split(None, 3)[2]
                if pending is not None:
                    settle(host)
                    blocks[host] = pending
                    pending = None
                execs[host] += 1
            elif c == b"I":
                building = []
            elif c == b"0" and building is not None:
                building.append(int(line.split(b":", 1)[0], 16))
            elif c == b"\n" and building is not None:
                pending, building = building, None
    for host in list(execs):
        settle(host)
    return counts


def symbolize(elf, pcs):
    """{pc: [(function, file:line), ...]} innermost frame first."""
    out = subprocess.run(
        ["llvm-symbolizer", "--inlines", "--demangle", "--obj", elf],
        input="".join(f"{pc:#x}\n" for pc in pcs),
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    chains = {}
    for pc, block in zip(pcs, out.strip("\n").split("\n\n")):
        lines = block.split("\n")
        chains[pc] = [(readable(lines[i]), lines[i + 1]) for i in range(0, len(lines) - 1, 2)]
    return chains


def readable(name):
    """A symbol without its hash and with the legacy mangling's escapes undone."""
    name = re.sub(r"::h[0-9a-f]{16}$", "", name)
    for esc, ch in (("$LT$", "<"), ("$GT$", ">"), ("$C$", ","), ("$u20$", " "), ("$RF$", "&"),
                    ("$BP$", "*"), ("$u5b$", "["), ("$u5d$", "]"), ("$u3b$", ";"), ("..", "::")):
        name = name.replace(esc, ch)
    return name


def ours(path):
    """True for a source file of this repository (not the standard library or a dependency)."""
    return path.startswith(ROOT)


def image_path(pil_args):
    """The ELF `host-sim pil` runs for these options (host_sim::pil::build_image's folders)."""
    opt = lambda name, default: next(
        (v for k, v in zip(pil_args, pil_args[1:] + [None]) if k == name), default)
    if opt("--image", None):
        return opt("--image", None)
    sub = opt("--board", "m7") + ("-lookahead2" if opt("--lookahead", "1") == "2" else "")
    return os.path.join(ROOT, "target/image", sub, "thumbv7em-none-eabihf/release/firmware-image")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--function", default="wbc::ik::Ik::step",
                    help="break this function down (substring of its demangled name)")
    ap.add_argument("--top", type=int, default=20)
    ap.add_argument("--host-sim", default=os.path.join(ROOT, "target/release/host-sim"))
    ap.add_argument("pil_args", nargs="*", help="options for `host-sim pil` (after --)")
    a = ap.parse_args()
    qemu = os.environ.get("QEMU_SYSTEM_ARM", os.path.join(ROOT, "target/qemu/usr/bin/qemu-system-arm"))
    tmp = tempfile.mkdtemp(prefix="mcu_profile.")
    try:
        log = os.path.join(tmp, "qemu.log")
        wrapper = os.path.join(tmp, "qemu")
        with open(wrapper, "w") as f:
            f.write(f'#!/bin/sh\nexec "{qemu}" "$@" -d exec,nochain,in_asm -D "{log}"\n')
        os.chmod(wrapper, 0o755)
        run = subprocess.run(
            [a.host_sim, "pil", "--out", os.path.join(tmp, "out"), *a.pil_args],
            env={**os.environ, "QEMU_SYSTEM_ARM": wrapper},
            capture_output=True, text=True, cwd=ROOT,
        )
        if run.returncode != 0:
            sys.exit(f"host-sim pil failed:\n{run.stdout}\n{run.stderr}")
        banner = next((l for l in run.stdout.splitlines() if l.startswith("firmware-image:")), None)
        counts = instruction_counts(log)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    chains = symbolize(image_path(a.pil_args), sorted(counts))
    total = sum(counts.values())
    # The function's calls: executions of its entry (the lowest pc whose outermost frame is it).
    mine = {pc: ch for pc, ch in chains.items() if any(a.function in f for f, _ in ch)}
    entries = [pc for pc, ch in mine.items() if a.function in ch[-1][0]]
    calls = counts[min(entries)] if entries else 0
    print(f"{banner}\n{total} guest instructions in the run; {a.function}: {calls} calls")
    if not calls:
        return
    outer = collections.Counter()
    for pc, ch in chains.items():
        outer[ch[-1][0] if ch else "?"] += counts[pc]
    print(f"\nout-of-line functions, instructions per call of {a.function} (whole run):")
    for name, n in outer.most_common(a.top):
        print(f"{n / calls:10.0f}  {name[:110]}")
    by_callee, by_line = collections.Counter(), collections.Counter()
    for pc, ch in mine.items():
        i = max(k for k, (f, _) in enumerate(ch) if a.function in f)
        by_callee[ch[i - 1][0] if i > 0 else "(its own lines)"] += counts[pc]
        src = next((l for f, l in ch if ours(l)), ch[i][1])
        by_line[os.path.relpath(src, ROOT) if ours(src) else src] += counts[pc]
    print(f"\n{a.function} with what is inlined into it, per call: "
          f"{sum(by_callee.values()) / calls:.0f} (out-of-line callees not included)")
    for name, n in by_callee.most_common(a.top):
        print(f"{n / calls:10.0f}  {name[:110]}")
    print("\nby innermost line of this repository's source (standard-library code inlined there counts to it):")
    for line, n in by_line.most_common(a.top):
        print(f"{n / calls:10.0f}  {line}")


if __name__ == "__main__":
    main()

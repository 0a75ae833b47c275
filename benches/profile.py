#!/usr/bin/env python3
"""Where a pamsnake run spends its time, by model component and by operation.

The CPU lanes inline the whole integrator into one function per instruction
set, so a profile by symbol says only "vectorised::run". This reads the
inline chain of every sampled address from the binary's line tables (the
release profile keeps them: debug = "line-tables-only") and names the
innermost part of the model it lies in.

    VK_ICD_FILENAMES=/nonexistent perf record -e cpu-clock -F 4000 -o n2.data \
        target/release/pamsnake bench --batch 128 --links 2 --lanes 4 --rk4-duration-s 0
    python3 benches/profile.py target/release/pamsnake n2.data [COMPONENT]

Component: the innermost frame whose source file (and, in dynamics.rs, whose
function) is a part of the model. "line unknown" counts instructions the
compiler merged from several lines (line 0 in the table). Operation: a
transcendental when a frame lies in src/real/math.rs; a division or square
root when the sampled instruction or the one before it is one (a timer sample
lands on or just after the instruction that stalls). With COMPONENT, the
innermost project lines within it are listed too.
"""

import bisect
import collections
import re
import subprocess
import sys

# (source file under src/, function-name prefix or None, component); first match wins.
PARTS = [
    ("linalg.rs", None, "solve (LU of W, Cholesky of M)"),
    ("model/chain.rs", None, "chains"),
    ("model/dynamics.rs", "add_chains", "chains"),
    ("model/friction.rs", None, "friction law"),
    ("model/linearisation.rs", None, "friction's K and P"),
    ("model/dynamics.rs", "assemble_mass", "mass matrix"),
    ("model/kinematics.rs", None, "kinematics, link forces"),
    ("model/dynamics.rs", "kinematics", "kinematics, link forces"),
    ("model/dynamics.rs", "bias_forces", "kinematics, link forces"),
    ("model/dynamics.rs", "apply_link_forces", "kinematics, link forces"),
    ("model/dynamics.rs", "add_friction", "kinematics, link forces"),
    ("model/control.rs", None, "control"),
    ("model/fourier.rs", None, "control"),
    ("model/dynamics.rs", None, "dynamics, other"),
    ("integration/stiff.rs", None, "stiff: stages, Newton updates, error, step control"),
    ("integration/rk4.rs", None, "rk4"),
    ("backends/cpu/", None, "pack, queue"),
]


def run(*args, stdin=None):
    return subprocess.run(args, input=stdin, capture_output=True, text=True, check=True).stdout


def sampled_addresses(binary, data):
    """Samples per address in the binary (symbol address + offset, as nm gives it)."""
    syms = {}
    for line in run("nm", binary).splitlines():
        p = line.split()
        if len(p) == 3:
            syms.setdefault(p[2], int(p[0], 16))
    name = binary.rsplit("/", 1)[-1]
    samples, total = collections.Counter(), 0
    for line in run("perf", "script", "-i", data, "-F", "ip,sym,symoff,dso", "--no-demangle", "-G").splitlines():
        if not line.strip():
            continue
        total += 1
        m = re.search(r"(\S+)\+0x([0-9a-f]+) \((.*)\)$", line.strip())
        if m and m.group(3).endswith(name) and m.group(1) in syms:
            samples[syms[m.group(1)] + int(m.group(2), 16)] += 1
    return samples, total


def inline_chains(binary, addrs):
    """Per address, [(function, file:line)], innermost first."""
    out = run("addr2line", "-a", "-i", "-f", "-C", "-e", binary, stdin="\n".join(hex(a) for a in addrs))
    chains, cur, lines, i = {}, None, out.splitlines(), 0
    while i < len(lines):
        if lines[i].startswith("0x"):
            cur = int(lines[i], 16)
            chains[cur] = []
            i += 1
        else:
            chains[cur].append((lines[i], lines[i + 1] if i + 1 < len(lines) else ""))
            i += 2
    return chains


def slow_instructions(binary, addrs):
    """A function telling whether an address is at, or just after, a division or square root."""
    dis = run("objdump", "-d", "--no-show-raw-insn", f"--start-address={min(addrs) - 64:#x}",
              f"--stop-address={max(addrs) + 16:#x}", binary)
    at, mnemonic = [], []
    for line in dis.splitlines():
        m = re.match(r"\s*([0-9a-f]+):\s+(\S+)", line)
        if m:
            at.append(int(m.group(1), 16))
            mnemonic.append(m.group(2))

    def kind(a):
        k = bisect.bisect_left(at, a)
        near = [mnemonic[j] for j in (k - 1, k) if 0 <= j < len(mnemonic)]
        if any(re.match(r"v?div[sp]d", x) for x in near):
            return "division"
        if any(re.match(r"v?sqrt[sp]d", x) for x in near):
            return "square root"
        return None

    return kind


def component(chain):
    for fn, loc in chain:
        if "/src/" not in loc:
            continue
        file = loc.split("/src/", 1)[1].split(":")[0]
        if loc.endswith(":?") or loc.endswith(":0"):
            if file.startswith("model/") or file.startswith("integration/"):
                return f"{file}, line unknown"
            continue
        for part, prefix, name in PARTS:
            if file.startswith(part) and (prefix is None or fn.startswith(prefix)):
                return name
    return "outside the integrator"


def main():
    binary, data = sys.argv[1], sys.argv[2]
    samples, total = sampled_addresses(binary, data)
    if not samples:
        sys.exit(f"no samples in {binary}")
    chains = inline_chains(binary, sorted(samples))
    slow = slow_instructions(binary, sorted(samples))
    inside = sum(samples.values())
    by_part, by_op = collections.Counter(), collections.Counter()
    for a, n in samples.items():
        chain = chains.get(a, [])
        by_part[component(chain)] += n
        if any("/src/real/math.rs" in loc for _, loc in chain):
            by_op["transcendental (sin, cos, tanh, expm1)"] += n
        else:
            by_op[slow(a) or "everything else"] += n
    print(f"{total} samples, {inside} in {binary} ({100 * inside / total:.0f}%)\n\nby component:")
    for name, n in by_part.most_common():
        print(f"  {100 * n / inside:5.1f}%  {name}")
    print("\nby operation:")
    for name, n in by_op.most_common():
        print(f"  {100 * n / inside:5.1f}%  {name}")
    if len(sys.argv) > 3:
        lines = collections.Counter()
        for a, n in samples.items():
            chain = chains.get(a, [])
            if component(chain) == sys.argv[3]:
                lines[next((f"{fn.split('<')[0]} {loc.split('/src/', 1)[1]}" for fn, loc in chain
                            if "/src/" in loc), "?")] += n
        print(f"\n{sys.argv[3]}, innermost project lines:")
        for line, n in lines.most_common(25):
            print(f"  {100 * n / inside:5.1f}%  {line}")


if __name__ == "__main__":
    main()

#!/usr/bin/env python3
"""Instructions by call site: a callgrind profile's self cost, summed by the
innermost inlined frame that lies in the code you can change.

`callgrind_annotate` charges inlined code to the file it came from, so a
slow `nalgebra` `fill` shows up as `nalgebra/src/base/iter.rs`, not as the
line of Rapier that called it. This reads a profile taken with
`--dump-instr=yes`, asks `addr2line -i` for each instruction's inline chain,
and sums the cost by the first frame (innermost first) whose path contains
SITE.

    valgrind --tool=callgrind --dump-instr=yes --callgrind-out-file=/tmp/cg.out \\
        target/release/shes bench physics --runs 1 --steps 1000
    python3 tools/callgrind_sites.py /tmp/cg.out target/release/shes rapier3d/src

The binary must be the one profiled (addresses move with every build).
Optional: --function REGEX keeps only the functions it matches, --top N.
"""

import argparse
import collections
import re
import subprocess


def self_costs(profile, function):
    """Self cost by instruction address, for functions matching `function`."""
    cost = collections.Counter()
    names = {}
    current = ""
    address = 0
    skip_next = False
    with open(profile) as lines:
        for line in lines:
            line = line.rstrip("\n")
            named = re.match(r"c?fn=\((\d+)\)(?: (.*))?", line)
            if named:
                if named.group(2):
                    names[named.group(1)] = named.group(2)
                if line.startswith("fn="):
                    current = names.get(named.group(1), "")
                continue
            if line.startswith("calls="):
                skip_next = True  # the next line is the call's inclusive cost
                continue
            if not line or line[0] not in "0123456789+-*":
                continue
            fields = line.split()
            position = fields[0]
            if position.startswith("0x"):
                address = int(position, 16)
            elif position.startswith("+"):
                address += int(position[1:])
            elif position.startswith("-"):
                address -= int(position[1:])
            if skip_next:
                skip_next = False
                continue
            if len(fields) >= 3 and re.search(function, current):
                cost[address] += int(fields[2])
    return cost


def inline_chains(binary, addresses):
    """Each address's frames, innermost first, as 'path:line' strings."""
    out = subprocess.run(
        ["addr2line", "-a", "-i", "-f", "-C", "-e", binary],
        input="\n".join(hex(a) for a in addresses),
        capture_output=True,
        text=True,
        check=True,
    ).stdout.splitlines()
    chains = {}
    current = None
    i = 0
    while i < len(out):
        if out[i].startswith("0x"):
            current = int(out[i], 16)
            chains[current] = []
            i += 1
            continue
        chains[current].append(out[i + 1].split(" ")[0])
        i += 2
    return chains


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("profile")
    parser.add_argument("binary")
    parser.add_argument("site", help="a path fragment, e.g. rapier3d/src or src/policy")
    parser.add_argument("--function", default=".", help="regex on function names")
    parser.add_argument("--top", type=int, default=40)
    args = parser.parse_args()

    cost = self_costs(args.profile, args.function)
    chains = inline_chains(args.binary, sorted(cost))
    by_site = collections.Counter()
    for address, frames in chains.items():
        site = next((f for f in frames if args.site in f), frames[-1] if frames else "?")
        by_site["/".join(site.split("/")[-3:])] += cost[address]
    total = sum(cost.values())
    print(f"{total:,} instructions")
    for site, n in by_site.most_common(args.top):
        print(f"{n:>14,} {100 * n / total:5.1f}%  {site}")


if __name__ == "__main__":
    main()

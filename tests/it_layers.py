#!/usr/bin/python3
"""it_layers.py - the shape of the C code (issue 11): no circles between source files, no long
functions, in core/, api/, cli/ and server/.

Usage: it_layers.py BIN_DIR SOURCE_DIR WORK_DIR [--report]

1. Circles. For every object file of those folders (the build's CMakeFiles/*.dir/*.c.o, found
   from BIN_DIR/..), `nm` gives the symbols it defines (T, D, B, R, ...) and the ones it uses
   (U). File A depends on file B when A uses a symbol B defines. Two files are in a circle when
   each reaches the other (a strongly connected component of more than one file, found with
   Tarjan's algorithm). A component that is not inside one of KNOWN_CIRCLES fails (a new
   circle, or a file joining a known one); a known one that shrank or is gone fails too, so
   that the list is updated and only ever shrinks.
2. Length. A function is counted from the line of its name to its closing brace (this
   project's style puts a function's braces in column 0). Any function over MAX_LINES that is
   not in KNOWN_LONG fails, as does a listed one that grew, shrank (lower its ceiling) or is
   no longer over the limit (remove it).
--report prints every component and every function over the limit, and exits 0.
"""
import os
import re
import subprocess
import sys

MAX_LINES = 150
FOLDERS = ("core", "api", "cli", "server")

# The circles left to untangle (issue 11, item 3 and 4), each as the set of files in it.
KNOWN_CIRCLES = [
]
# The functions over MAX_LINES left to split: "file:function" -> lines today (a ceiling).
KNOWN_LONG = {
}


def objects(build, src):
    """{source path relative to the tree: object path} of the four folders (objects of sources
    no longer in the tree, left behind in a build directory, are skipped)."""
    out = {}
    for folder in FOLDERS:
        cm = os.path.join(build, folder, "CMakeFiles")
        if not os.path.isdir(cm):
            continue
        for root, _dirs, files in os.walk(cm):
            for f in files:
                name = folder + "/" + f[:-2]
                if f.endswith(".c.o") and os.path.exists(os.path.join(src, name)):
                    out[name] = os.path.join(root, f)
    return out


def symbols(obj):
    defined, used = set(), set()
    p = subprocess.run(["nm", obj], stdout=subprocess.PIPE, check=True, text=True)
    for line in p.stdout.splitlines():
        parts = line.split()
        if len(parts) == 2 and parts[0] == "U":
            used.add(parts[1])
        elif len(parts) == 3 and parts[1] in "TDBRGSVW":
            defined.add(parts[2])
    return defined, used


def components(nodes, edges):
    """Tarjan's strongly connected components (iterative)."""
    index, low, on, stack, comps, counter = {}, {}, set(), [], [], [0]
    for root in sorted(nodes):
        if root in index:
            continue
        work = [(root, iter(sorted(edges[root])))]
        index[root] = low[root] = counter[0]
        counter[0] += 1
        stack.append(root)
        on.add(root)
        while work:
            v, it = work[-1]
            for w in it:
                if w not in index:
                    index[w] = low[w] = counter[0]
                    counter[0] += 1
                    stack.append(w)
                    on.add(w)
                    work.append((w, iter(sorted(edges[w]))))
                    break
                if w in on:
                    low[v] = min(low[v], index[w])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[v])
                if low[v] == index[v]:
                    comp = set()
                    while True:
                        w = stack.pop()
                        on.discard(w)
                        comp.add(w)
                        if w == v:
                            break
                    comps.append(comp)
    return comps


def long_functions(src):
    """{"file:function": lines} of the functions over MAX_LINES."""
    out = {}
    head = re.compile(r"^[A-Za-z_][^;()]*?\b([A-Za-z_]\w*)\s*\(")
    for folder in FOLDERS:
        d = os.path.join(src, folder)
        if not os.path.isdir(d):
            continue
        for f in sorted(os.listdir(d)):
            if not f.endswith(".c"):
                continue
            lines = open(os.path.join(d, f), encoding="utf-8").read().split("\n")
            name, start = None, None
            for i, line in enumerate(lines):
                m = head.match(line)
                if m and not line.startswith(("typedef", "struct ", "static const", "#")) \
                        or (m and line.startswith("static const") and line.rstrip().endswith(")")):
                    name, start = m.group(1), i
                elif line == "{" and name is None:
                    name, start = "?", i
                elif line.startswith("}") and name is not None and start is not None:
                    if line.startswith("};"):
                        name = start = None
                        continue
                    n = i - start + 1
                    if n > MAX_LINES:
                        out["%s/%s:%s" % (folder, f, name)] = n
                    name = start = None
    return out


def main():
    bin_dir, src = sys.argv[1], sys.argv[2]
    report = "--report" in sys.argv[4:]
    build = os.path.dirname(os.path.abspath(bin_dir))
    objs = objects(build, src)
    if len(objs) < 20:
        print("FAIL: found only %d object files under %s" % (len(objs), build))
        return 1
    syms = {s: symbols(o) for s, o in objs.items()}
    owner = {}
    for s, (defined, _used) in syms.items():
        for d in defined:
            owner.setdefault(d, s)
    edges = {s: {owner[u] for u in used if u in owner and owner[u] != s}
             for s, (_d, used) in syms.items()}
    comps = [c for c in components(set(objs), edges) if len(c) > 1]
    fails = []
    for c in comps:
        if report:
            print("circle of %d files: %s" % (len(c), " ".join(sorted(c))))
        if not any(c <= k for k in KNOWN_CIRCLES):
            fails.append("a new circle (or a known one grown): " + " ".join(sorted(c)))
    for k in KNOWN_CIRCLES:
        if not any(c == k for c in comps):
            fails.append("the known circle %s changed or is gone: update KNOWN_CIRCLES to %s"
                         % (" ".join(sorted(k)), [sorted(c) for c in comps if c & k]))
    longf = long_functions(src)
    for f, n in sorted(longf.items()):
        if report:
            print("%s: %d lines" % (f, n))
        if f not in KNOWN_LONG:
            fails.append("%s is %d lines (over %d): split it" % (f, n, MAX_LINES))
        elif n > KNOWN_LONG[f]:
            fails.append("%s grew to %d lines (listed at %d)" % (f, n, KNOWN_LONG[f]))
    for f, n in KNOWN_LONG.items():
        if f not in longf:
            fails.append("%s is no longer over %d lines: remove it from KNOWN_LONG" % (f, MAX_LINES))
        elif longf[f] < n:
            fails.append("%s shrank to %d lines: lower its KNOWN_LONG ceiling" % (f, longf[f]))
    print("it_layers: %d object files, %d circles (%d files in them), %d functions over %d lines"
          % (len(objs), len(comps), sum(len(c) for c in comps), len(longf), MAX_LINES))
    if report:
        return 0
    for f in fails:
        print("FAIL:", f)
    return 1 if fails else 0


if __name__ == "__main__":
    sys.exit(main())

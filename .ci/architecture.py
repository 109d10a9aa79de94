#!/usr/bin/env python3
"""Architecture rules of the sbw workspace, checked by CI (.ci/run) before clippy.

    python3 .ci/architecture.py              check the workspace around this script
    python3 .ci/architecture.py --self-test  test the Rust parser and the rules on inline examples

Four rules, each with its table right below:
  1. crate graph: layers point down, pure crates do no I/O (normal dependencies, transitively);
  2. no import cycle between the modules (files) of any crate;
  3. no source file longer than MAX_FILE_LINES before its first #[cfg(test)];
  4. clippy's too_many_lines is on for every crate and never allowed away.
Exit status 1 with one line per offender when a rule is broken, 0 with a summary otherwise.
Python 3.11+ standard library only.
"""

import json
import os
import re
import subprocess
import sys
import tomllib
import unittest

# ---------------------------------------------------------------------------------------------
# Rule 1: the crate graph.
# Layers, bottom to top. A normal dependency between workspace crates points strictly down
# (dev-dependencies may break the layering: tests may use anything). A workspace crate that is in
# no layer is an error: place it here when you add it.
LAYERS = [
    ("foundations", ["sbw-schemas", "sbw-stats"]),
    ("configuration", ["sbw-config"]),
    ("pure cores", ["sbw-plant", "sbw-controller"]),
    ("identification", ["sbw-identify"]),
    ("transport, hardware, in-process loop", ["sbw-bus", "sbw-bridge", "sbw-sim"]),
    ("node runtime, studies", ["sbw-runtime", "sbw-studies"]),
    ("nodes", ["sbw-nodes"]),
    ("launcher", ["sbw-launch"]),
    ("tools", ["sbw-faults", "sbw-secure"]),
    ("tools built on tools", ["sbw-bench"]),
    ("binary, workspace tests", ["sbw", "sbw-tests"]),
]

# A name in these lists matches the crate of that name and every `name-*` crate (zenoh-link-tls).
TRANSPORT = ["sbw-bus", "tokio", "zenoh", "iceoryx2"]
DOMAIN = ["sbw-plant", "sbw-controller", "sbw-sim", "sbw-studies", "sbw-bridge", "sbw-nodes"]

# (crates, crates they must not depend on through normal dependencies, transitively, why)
FORBIDDEN = [
    (
        ["sbw-schemas", "sbw-plant", "sbw-controller", "sbw-stats", "sbw-config", "sbw-identify"],
        TRANSPORT,
        "pure cores and leaves do no I/O",
    ),
    (
        ["sbw-controller"],
        ["sbw-plant"],
        "the controller does not know what is on the other side of the bus",
    ),
    (
        ["sbw-bridge"],
        ["sbw-bus", "sbw-runtime"],
        "the bridge holds the hardware side without a bus; its node lives in sbw-nodes",
    ),
    (
        ["sbw-sim", "sbw-studies"],
        ["sbw-bus", "sbw-runtime", "tokio", "zenoh", "iceoryx2"],
        "the in-process loop calls the pure cores directly",
    ),
    (["sbw-runtime"], DOMAIN, "the node runtime moves messages and knows no domain"),
]

# Crates nothing may depend on, whatever the kind of dependency.
NO_DEPENDENTS = ["sbw"]

# Rule 2: no module cycle. Trees skipped wherever they appear.
SKIPPED_DIRS = {"vendor", "fuzz", "target", ".git"}

# Rule 3: file size.
MAX_FILE_LINES = 600

# Rule 4: the long-function lint.
LINT = "too_many_lines"
LINT_THRESHOLD_KEY = "too-many-lines-threshold"
MAX_LINT_THRESHOLD = 120


# ---------------------------------------------------------------------------------------------
# Rule 1


def matches(name, patterns):
    return any(name == p or name.startswith(p + "-") for p in patterns)


def layer_index():
    index = {}
    for level, (_, crates) in enumerate(LAYERS):
        for crate in crates:
            index[crate] = level
    return index


def normal_graph(metadata):
    """Package name -> names of its normal (not dev, not build) dependencies, from `resolve`."""
    names = {p["id"]: p["name"] for p in metadata["packages"]}
    graph = {}
    for node in metadata["resolve"]["nodes"]:
        deps = graph.setdefault(names[node["id"]], set())
        for dep in node["deps"]:
            if any(k["kind"] is None for k in dep["dep_kinds"]):
                deps.add(names[dep["pkg"]])
    return graph


def dependency_path(graph, start, forbidden):
    """Shortest chain start -> ... -> a crate matching `forbidden`, or None."""
    parent = {start: None}
    queue = [start]
    while queue:
        nxt = []
        for name in queue:
            for dep in sorted(graph.get(name, ())):
                if dep in parent:
                    continue
                parent[dep] = name
                if matches(dep, forbidden):
                    chain = [dep]
                    while parent[chain[-1]] is not None:
                        chain.append(parent[chain[-1]])
                    return list(reversed(chain))
                nxt.append(dep)
        queue = nxt
    return None


def check_crate_graph(metadata):
    """Returns (violations, summary) for rule 1."""
    problems = []
    members = {p["id"]: p for p in metadata["packages"] if p["id"] in metadata["workspace_members"]}
    member_names = {p["name"] for p in members.values()}
    level = layer_index()
    for name in sorted(member_names - set(level)):
        problems.append(f"crate {name} is in no layer: add it to LAYERS in .ci/architecture.py")

    edges = 0
    for pkg in sorted(members.values(), key=lambda p: p["name"]):
        for dep in pkg["dependencies"]:
            if dep["name"] in NO_DEPENDENTS:
                problems.append(
                    f"{pkg['name']} depends on {dep['name']} ({dep['kind'] or 'normal'}): "
                    f"nothing depends on the binary crate"
                )
            if dep["kind"] is not None or dep["name"] not in member_names:
                continue
            edges += 1
            here, there = level.get(pkg["name"]), level.get(dep["name"])
            if here is not None and there is not None and there >= here:
                problems.append(
                    f"{pkg['name']} (layer {here}: {LAYERS[here][0]}) depends on {dep['name']} "
                    f"(layer {there}: {LAYERS[there][0]}): dependencies point down the layers"
                )

    graph = normal_graph(metadata)
    for crates, forbidden, why in FORBIDDEN:
        for crate in crates:
            if crate not in member_names:
                continue
            chain = dependency_path(graph, crate, forbidden)
            if chain:
                problems.append(
                    f"{crate} depends on {chain[-1]} ({' -> '.join(chain)}): {why}"
                )
    summary = f"{len(member_names)} crates in {len(LAYERS)} layers, {edges} edges point down"
    return problems, summary


# ---------------------------------------------------------------------------------------------
# Rust lexer: tokens without comments; string literals keep their value (for #[path]).

IDENT = "ident"
PUNCT = "punct"
LIT = "lit"
STR = "str"
LIFETIME = "lifetime"


class Token:
    __slots__ = ("kind", "text", "line")

    def __init__(self, kind, text, line):
        self.kind, self.text, self.line = kind, text, line

    def __repr__(self):
        return f"{self.kind}:{self.text}@{self.line}"


def _is_ident_start(c):
    return c == "_" or c.isalpha()


def _is_ident_char(c):
    return c == "_" or c.isalnum()


def lex(src):
    tokens = []
    i, n, line = 0, len(src), 1

    def skip_string(j):
        """j after the opening quote of a normal string; returns (index after it, value, line)."""
        nonlocal line
        start = j
        while j < n and src[j] != '"':
            if src[j] == "\\":
                j += 1
            if j < n and src[j] == "\n":
                line += 1
            j += 1
        return j + 1, src[start:j]

    def skip_raw_string(j):
        """j at the `#`s or quote after the r prefix."""
        nonlocal line
        hashes = 0
        while j < n and src[j] == "#":
            hashes += 1
            j += 1
        j += 1  # the quote
        close = '"' + "#" * hashes
        end = src.find(close, j)
        end = n if end < 0 else end
        value = src[j:end]
        line += value.count("\n")
        return end + len(close), value

    while i < n:
        c = src[i]
        if c == "\n":
            line += 1
            i += 1
        elif c.isspace():
            i += 1
        elif src.startswith("//", i):
            end = src.find("\n", i)
            i = n if end < 0 else end
        elif src.startswith("/*", i):
            depth, i = 1, i + 2
            while i < n and depth:
                if src.startswith("/*", i):
                    depth, i = depth + 1, i + 2
                elif src.startswith("*/", i):
                    depth, i = depth - 1, i + 2
                else:
                    if src[i] == "\n":
                        line += 1
                    i += 1
        elif c == '"':
            first = line
            i, value = skip_string(i + 1)
            tokens.append(Token(STR, value, first))
        elif c == "'":
            if i + 1 < n and src[i + 1] == "\\":
                end = src.find("'", i + 3)
                i = n if end < 0 else end + 1
                tokens.append(Token(LIT, "'char'", line))
            elif i + 2 < n and src[i + 2] == "'" and src[i + 1] != "\n":
                i += 3
                tokens.append(Token(LIT, "'char'", line))
            else:
                j = i + 1
                while j < n and _is_ident_char(src[j]):
                    j += 1
                tokens.append(Token(LIFETIME, src[i:j], line))
                i = j
        elif _is_ident_start(c) or (c == "$" and i + 1 < n and _is_ident_start(src[i + 1])):
            j = i + 1
            while j < n and _is_ident_char(src[j]):
                j += 1
            word = src[i:j]
            nxt = src[j] if j < n else ""
            if word in ("r", "br", "cr") and (nxt == '"' or src.startswith("#", j) and
                                                  re.match(r'#+"', src[j:j + 64])):
                first = line
                i, value = skip_raw_string(j)
                tokens.append(Token(STR, value, first))
            elif word in ("b", "c") and nxt == '"':
                first = line
                i, value = skip_string(j + 1)
                tokens.append(Token(STR, value, first))
            elif word == "b" and nxt == "'":
                end = src.find("'", j + 3) if src[j + 1:j + 2] == "\\" else j + 2
                i = n if end < 0 else end + 1
                tokens.append(Token(LIT, "b'char'", line))
            elif word == "r" and nxt == "#" and j + 1 < n and _is_ident_start(src[j + 1]):
                k = j + 1
                while k < n and _is_ident_char(src[k]):
                    k += 1
                tokens.append(Token(IDENT, src[j + 1:k], line))
                i = k
            else:
                tokens.append(Token(IDENT, word, line))
                i = j
        elif c.isdigit():
            j = i + 1
            while j < n and (_is_ident_char(src[j]) or
                             (src[j] == "." and j + 1 < n and src[j + 1].isdigit())):
                j += 1
            tokens.append(Token(LIT, src[i:j], line))
            i = j
        elif src.startswith("::", i):
            tokens.append(Token(PUNCT, "::", line))
            i += 2
        else:
            tokens.append(Token(PUNCT, c, line))
            i += 1
    return tokens


# ---------------------------------------------------------------------------------------------
# Items of one file: module declarations and the paths it refers to, outside #[cfg(test)].

ITEM_KEYWORDS = {
    "fn", "impl", "struct", "enum", "trait", "type", "mod", "use", "const", "static", "unsafe",
    "extern", "async", "macro_rules", "union", "let",
}
PATH_STARTS = {"crate", "$crate", "self", "super"}
OPEN = {"(": ")", "[": "]", "{": "}"}


def matching(tokens, i):
    """Index of the bracket closing the one at tokens[i]."""
    depth = 0
    for j in range(i, len(tokens)):
        t = tokens[j]
        if t.kind != PUNCT:
            continue
        if t.text in OPEN:
            depth += 1
        elif t.text in (")", "]", "}"):
            depth -= 1
            if depth == 0:
                return j
    return len(tokens) - 1


def _cfg_requires_test(tokens):
    """tokens: the predicate of cfg(...). True when it can only hold in a test build."""

    def parse(i):
        t = tokens[i]
        if t.kind == IDENT and i + 1 < len(tokens) and tokens[i + 1].text == "(":
            end = matching(tokens, i + 1)
            args, j = [], i + 2
            while j < end:
                value, j = parse(j)
                args.append(value)
                if j < end and tokens[j].text == ",":
                    j += 1
            if t.text == "all":
                return any(args), end + 1
            if t.text == "any":
                return bool(args) and all(args), end + 1
            return False, end + 1
        j = i + 1
        while j < len(tokens) and tokens[j].text not in (",", ")"):
            j += 1
        return t.kind == IDENT and t.text == "test" and j == i + 1, j

    return bool(tokens) and parse(0)[0]


def attribute_is_cfg_test(body):
    """body: the tokens between #[ and ]."""
    return (len(body) >= 3 and body[0].text == "cfg" and body[1].text == "("
            and _cfg_requires_test(body[2:-1]))


def skip_item(tokens, i):
    """Index after the item (or field, arm, statement) starting at tokens[i]."""
    n = len(tokens)
    while i + 1 < n and tokens[i].text == "#" and tokens[i + 1].text == "[":
        i = matching(tokens, i + 1) + 1
    j = i
    if j < n and tokens[j].text == "pub":
        j += 1
        if j < n and tokens[j].text == "(":
            j = matching(tokens, j) + 1
    commas_end = not (j < n and tokens[j].kind == IDENT and tokens[j].text in ITEM_KEYWORDS)
    depth = 0
    while i < n:
        t = tokens[i]
        if t.kind == PUNCT:
            if t.text == "{":
                i = matching(tokens, i) + 1
                if depth == 0:
                    return i + 1 if i < n and tokens[i].text == ";" else i
                continue
            if t.text in "([":
                depth += 1
            elif t.text in ")]":
                depth -= 1
            elif t.text == "}" and depth <= 0:
                return i
            elif depth == 0 and (t.text == ";" or (commas_end and t.text == ",")):
                return i + 1
        i += 1
    return n


def parse_use_tree(tokens, i, prefix, out, line):
    """Appends every path of the use tree at tokens[i] to out; returns the index after it."""
    segs = list(prefix)
    n = len(tokens)
    while i < n:
        t = tokens[i]
        if t.text == "{":
            i += 1
            while i < n and tokens[i].text != "}":
                i = parse_use_tree(tokens, i, segs, out, line)
                if i < n and tokens[i].text == ",":
                    i += 1
            return i + 1
        if t.text == "*":
            out.append((segs, line))
            return i + 1
        if t.kind != IDENT:
            return i
        segs.append(t.text)
        i += 1
        if i < n and tokens[i].text == "::":
            i += 1
            continue
        if i + 1 < n and tokens[i].text == "as":
            i += 2
        out.append((segs, line))
        return i
    return i


class FileItems:
    """What one file declares and refers to.

    mods:  (scope, name, path attribute or None, line) for every `mod name;` outside tests
    scopes: inline module paths (tuples) -> set of child module names declared there
    refs:  (scope, segments, line, is_use) for every path that may name a module of the crate
    """

    def __init__(self):
        self.mods = []
        self.scopes = {(): set()}
        self.refs = []


def scan_file(src):
    tokens = lex(src)
    items = FileItems()
    n = len(tokens)
    # Inner #![cfg(test)] at the top: the whole file is test code.
    if n > 3 and tokens[0].text == "#" and tokens[1].text == "!" and tokens[2].text == "[":
        end = matching(tokens, 2)
        if attribute_is_cfg_test(tokens[3:end]):
            return items, True
    scope = []  # names of the inline modules we are in
    brace_owner = []  # per open brace: True when it opened an inline module
    path_attr = None
    i = 0
    while i < n:
        t = tokens[i]
        prev = tokens[i - 1].text if i else ""
        if t.text == "#" and i + 1 < n and tokens[i + 1].text in ("[", "!"):
            bracket = i + 1 if tokens[i + 1].text == "[" else i + 2
            if bracket >= n or tokens[bracket].text != "[":
                i += 1
                continue
            end = matching(tokens, bracket)
            body = tokens[bracket + 1:end]
            if attribute_is_cfg_test(body):
                if tokens[i + 1].text == "!":  # #![cfg(test)] inside an inline module
                    depth, j = 0, end + 1
                    while j < n and not (tokens[j].text == "}" and depth == 0):
                        depth += {"{": 1, "}": -1}.get(tokens[j].text, 0)
                        j += 1
                    i = j
                else:
                    i = skip_item(tokens, end + 1)
                continue
            if len(body) == 3 and body[0].text == "path" and body[2].kind == STR:
                path_attr = body[2].text
            i = end + 1
            continue
        if t.kind == IDENT and t.text == "mod" and i + 1 < n and tokens[i + 1].kind == IDENT:
            name = tokens[i + 1].text
            after = tokens[i + 2].text if i + 2 < n else ""
            items.scopes.setdefault(tuple(scope), set()).add(name)
            if after == ";":
                items.mods.append((tuple(scope), name, path_attr, t.line))
                path_attr = None
                i += 3
                continue
            if after == "{":
                scope.append(name)
                items.scopes.setdefault(tuple(scope), set())
                brace_owner.append(True)
                path_attr = None
                i += 3
                continue
        if t.kind == IDENT and t.text == "use" and prev != "::":
            paths = []
            j = i + 1
            if j < n and tokens[j].text == "::":  # `use ::extern_crate`
                i = skip_item(tokens, i)
                continue
            j = parse_use_tree(tokens, j, [], paths, t.line)
            for segs, line in paths:
                items.refs.append((tuple(scope), segs, line, True))
            i = j
            continue
        if t.kind == IDENT and t.text == "in" and prev == "(" and i >= 2 and \
                tokens[i - 2].text == "pub":  # pub(in crate::a): a visibility, not a use
            i = matching(tokens, i - 1) + 1
            continue
        if t.kind == IDENT and prev not in ("::", ".") and i + 1 < n and \
                tokens[i + 1].text == "::":
            segs, j = [t.text], i + 1
            while j + 1 < n and tokens[j].text == "::" and tokens[j + 1].kind == IDENT:
                segs.append(tokens[j + 1].text)
                j += 2
            items.refs.append((tuple(scope), segs, t.line, False))
            i = j
            continue
        if t.text == "{":
            brace_owner.append(False)
        elif t.text == "}" and brace_owner:
            if brace_owner.pop():
                scope.pop()
        if t.text in (";", "{", "}"):
            path_attr = None
        i += 1
    return items, False


# ---------------------------------------------------------------------------------------------
# Module trees of the crates, and the graph between their files.


class Module:
    def __init__(self, path, file, items):
        self.path = path  # tuple of names; () is the crate root
        self.file = file
        self.items = items


def module_name(path):
    return "::".join(("crate",) + tuple(path))


def children_dir(file, is_root):
    base, stem = os.path.split(file)
    stem = os.path.splitext(stem)[0]
    return base if is_root or stem == "mod" else os.path.join(base, stem)


def read_text(path):
    with open(path, encoding="utf-8") as f:
        return f.read()


def load_crate(root_file, read=read_text, exists=os.path.isfile):
    """All file modules reachable from root_file through `mod` declarations outside tests.

    Returns (modules by path, problems)."""
    modules, problems = {}, []
    pending = [((), root_file, True)]
    while pending:
        path, file, is_root = pending.pop()
        items, test_only = scan_file(read(file))
        if test_only:
            continue
        modules[path] = Module(path, file, items)
        child_dir = children_dir(file, is_root)
        for scope, name, attr, line in items.mods:
            if attr is not None:
                base = os.path.dirname(file) if not scope else os.path.join(child_dir, *scope)
                candidates = [os.path.join(base, attr)]
            else:
                base = os.path.join(child_dir, *scope)
                candidates = [os.path.join(base, name + ".rs"), os.path.join(base, name, "mod.rs")]
            found = [c for c in candidates if exists(c)]
            if not found:
                problems.append(f"{file}:{line}: mod {name}: no file among {candidates}")
                continue
            pending.append((path + scope + (name,), found[0], False))
    return modules, problems


def resolve(modules, module, scope, segs):
    """The deepest file module the path names, or None when it leaves the crate."""
    here = module.path + scope
    head, rest = segs[0], list(segs[1:])
    if head in ("crate", "$crate"):
        base = ()
    elif head == "self":
        base = here
    elif head == "super":
        base = here[:-1] if here else None
        while base is not None and rest and rest[0] == "super":
            base = base[:-1] if base else None
            rest.pop(0)
        if base is None:
            return None
    elif head in module.items.scopes.get(scope, ()):
        base, rest = here, [head] + rest
    else:
        return None
    full = base + tuple(s for s in rest if s != "self")
    for cut in range(len(full), -1, -1):
        if full[:cut] in modules:
            return full[:cut]
    return None


def module_edges(modules):
    """{(from, to): first line} between distinct file modules."""
    edges = {}
    for module in modules.values():
        for scope, segs, line, is_use in module.items.refs:
            if not is_use and segs[0] not in PATH_STARTS and \
                    segs[0] not in module.items.scopes.get(scope, ()):
                continue
            target = resolve(modules, module, scope, segs)
            if target is not None and target != module.path:
                edges.setdefault((module.path, target), line)
    return edges


def strongly_connected(nodes, edges):
    """Tarjan's algorithm, iterative. Returns the components (lists of nodes)."""
    succ = {v: [] for v in nodes}
    for a, b in edges:
        succ[a].append(b)
    index, low, on_stack, stack, out, counter = {}, {}, set(), [], [], [0]
    for start in sorted(nodes):
        if start in index:
            continue
        work = [(start, 0)]
        while work:
            v, k = work.pop()
            if k == 0:
                index[v] = low[v] = counter[0]
                counter[0] += 1
                stack.append(v)
                on_stack.add(v)
            if k < len(succ[v]):
                work.append((v, k + 1))
                w = succ[v][k]
                if w not in index:
                    work.append((w, 0))
                elif w in on_stack:
                    low[v] = min(low[v], index[w])
                continue
            if low[v] == index[v]:
                comp = []
                while True:
                    w = stack.pop()
                    on_stack.discard(w)
                    comp.append(w)
                    if w == v:
                        break
                out.append(comp)
            if work:
                parent = work[-1][0]
                low[parent] = min(low[parent], low[v])
    return out


def module_cycles(modules):
    """[(sorted component, [(from, to, file, line)])] for every cycle."""
    edges = module_edges(modules)
    cycles = []
    for comp in strongly_connected(list(modules), edges):
        if len(comp) < 2:
            continue
        members = set(comp)
        ties = sorted(
            (a, b, modules[a].file, line) for (a, b), line in edges.items()
            if a in members and b in members
        )
        cycles.append((sorted(comp), ties))
    return cycles, len(edges)


def crate_roots(package):
    """(label, root file) of every target whose root is under the package's src/."""
    src = os.path.join(os.path.dirname(package["manifest_path"]), "src") + os.sep
    roots = []
    for target in package["targets"]:
        if target["src_path"].startswith(src):
            label = package["name"]
            if not set(target["kind"]) & {"lib", "proc-macro"} and target["name"] != label:
                label += f" ({'/'.join(target['kind'])} {target['name']})"
            roots.append((label, target["src_path"]))
    return roots


def check_module_cycles(packages):
    """Returns (violations, summary, files by kind) for rule 2 over the workspace packages."""
    problems, n_modules, n_edges, crates = [], 0, 0, 0
    live, test_only = set(), set()
    for package in packages:
        for label, root in crate_roots(package):
            modules, missing = load_crate(root)
            crates += 1
            problems.extend(missing)
            n_modules += len(modules)
            live.update(m.file for m in modules.values())
            cycles, count = module_cycles(modules)
            n_edges += count
            for comp, ties in cycles:
                names = ", ".join(module_name(p) for p in comp)
                ties_text = "; ".join(
                    f"{module_name(a)} -> {module_name(b)} ({os.path.relpath(f)}:{line})"
                    for a, b, f, line in ties
                )
                problems.append(f"{label}: module cycle {{{names}}}: {ties_text}")
        src = os.path.join(os.path.dirname(package["manifest_path"]), "src")
        for path in rust_files(src):
            if path not in live:
                test_only.add(path)
    summary = f"{n_modules} modules of {crates} crates, {n_edges} edges, no cycle"
    return problems, summary, live, test_only


# ---------------------------------------------------------------------------------------------
# Rule 3 and rule 4


def rust_files(top):
    for base, dirs, files in os.walk(top):
        dirs[:] = sorted(d for d in dirs if d not in SKIPPED_DIRS)
        for f in sorted(files):
            if f.endswith(".rs"):
                yield os.path.join(base, f)


CFG_TEST_LINE = re.compile(r"^\s*#\[cfg\(test\)\]")


def lines_before_tests(text):
    lines = text.splitlines()
    for k, line in enumerate(lines):
        if CFG_TEST_LINE.match(line):
            return k
    return len(lines)


def check_file_sizes(files):
    problems, longest = [], (0, "")
    for path in sorted(files):
        if "tests" in path.split(os.sep):
            continue
        with open(path, encoding="utf-8") as f:
            count = lines_before_tests(f.read())
        longest = max(longest, (count, path))
        if count > MAX_FILE_LINES:
            problems.append(
                f"{os.path.relpath(path)}: {count} lines before its tests "
                f"(at most {MAX_FILE_LINES}): split it into modules with one job each"
            )
    summary = f"{len(files)} source files of at most {MAX_FILE_LINES} lines"
    if longest[1]:
        summary += f" (longest {longest[0]}: {os.path.relpath(longest[1])})"
    return problems, summary


def lint_allowances(src):
    """Lines of every allow/expect(... clippy::too_many_lines ...) attribute, comments excluded."""
    tokens = lex(src)
    found = []
    for i, t in enumerate(tokens):
        if t.kind == IDENT and t.text in ("allow", "expect") and i + 1 < len(tokens) and \
                tokens[i + 1].text == "(":
            end = matching(tokens, i + 1)
            body = tokens[i + 2:end]
            for k in range(len(body) - 2):
                if body[k].text == "clippy" and body[k + 1].text == "::" and \
                        body[k + 2].text == LINT:
                    found.append(t.line)
    return found


def check_lints(root, packages):
    problems = []
    with open(os.path.join(root, "Cargo.toml"), "rb") as f:
        manifest = tomllib.load(f)
    level = manifest.get("workspace", {}).get("lints", {}).get("clippy", {}).get(LINT)
    level = level.get("level") if isinstance(level, dict) else level
    if level not in ("warn", "deny", "forbid"):
        problems.append(f"Cargo.toml: [workspace.lints.clippy] {LINT} = \"warn\" is missing")
    clippy_toml = os.path.join(root, "clippy.toml")
    threshold = None
    if os.path.isfile(clippy_toml):
        with open(clippy_toml, "rb") as f:
            threshold = tomllib.load(f).get(LINT_THRESHOLD_KEY)
    if not isinstance(threshold, int) or threshold > MAX_LINT_THRESHOLD:
        problems.append(f"clippy.toml: {LINT_THRESHOLD_KEY} = {MAX_LINT_THRESHOLD} is missing")
    scanned = 0
    for package in packages:
        with open(package["manifest_path"], "rb") as f:
            own = tomllib.load(f)
        if own.get("lints", {}).get("workspace") is not True:
            problems.append(
                f"{os.path.relpath(package['manifest_path'])}: [lints] workspace = true is missing"
            )
        for path in rust_files(os.path.dirname(package["manifest_path"])):
            scanned += 1
            with open(path, encoding="utf-8") as f:
                for line in lint_allowances(f.read()):
                    problems.append(
                        f"{os.path.relpath(path)}:{line}: allow(clippy::{LINT}): split the "
                        f"function into functions of at most {MAX_LINT_THRESHOLD} lines instead"
                    )
    return problems, f"clippy::{LINT} on in every crate, allowed nowhere ({scanned} files)"


# ---------------------------------------------------------------------------------------------


def cargo_metadata(root):
    out = subprocess.run(
        ["cargo", "metadata", "--format-version", "1"],
        cwd=root, check=True, capture_output=True, text=True,
    )
    return json.loads(out.stdout)


def main(root):
    os.chdir(root)
    metadata = cargo_metadata(root)
    packages = sorted(
        (p for p in metadata["packages"] if p["id"] in metadata["workspace_members"]),
        key=lambda p: p["name"],
    )
    results = []
    problems, summary = check_crate_graph(metadata)
    results.append(("crate graph", problems, summary))
    problems, summary, live, _ = check_module_cycles(packages)
    results.append(("module cycles", problems, summary))
    results.append(("file size", *check_file_sizes(live)))
    results.append(("lints", *check_lints(root, packages)))

    broken = [(rule, p) for rule, problems, _ in results for p in problems]
    if broken:
        for rule, problem in broken:
            print(f"architecture: {rule}: {problem}", file=sys.stderr)
        rules = sorted({rule for rule, _ in broken})
        print(
            f"architecture: {len(broken)} offence(s) against {len(rules)} rule(s) "
            f"({', '.join(rules)}); the rules are at the top of .ci/architecture.py",
            file=sys.stderr,
        )
        return 1
    for rule, _, summary in results:
        print(f"architecture: {rule}: ok: {summary}")
    return 0


if __name__ == "__main__":
    if "--self-test" in sys.argv[1:]:
        sys.dont_write_bytecode = True
        sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
        import architecture_test  # noqa: E402

        suite = unittest.defaultTestLoader.loadTestsFromModule(architecture_test)
        result = unittest.TextTestRunner(verbosity=1).run(suite)
        sys.exit(0 if result.wasSuccessful() else 1)
    sys.exit(main(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))

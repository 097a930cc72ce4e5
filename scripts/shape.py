#!/usr/bin/env python3
"""The shape of the core at git revisions (issue 24's before/after table), measured from the
tree, not guessed.

Usage: scripts/shape.py [REV ...]   (default: bcfabab HEAD), run inside the repository.

Per revision, over `src/**.rs` (production code: `tests.rs` files and `#[cfg(test)] mod
tests { .. }` blocks are left out, so moving tests to a sibling file changes no figure but
the line counts, which count whole files as `wc -l` does):
  - lines per module (`src/<dir>/`, plus `src/*.rs` as `(root files)`), whole files;
  - error types: `enum` or `struct` definitions whose name ends in `Error`;
  - `String`-carrying error variants: variants of those enums with a field of type `String`;
  - step/plan types: struct, enum and type-alias definitions under `src/mpc/` and
    `src/milp/` named like the step vocabulary (`Plan`, `Step`, `Decided`, `Decision`,
    `Soft`), listed;
  - spec loaders: functions in `src/` and `python/src/` that decode spec bytes
    (call `syntax::decode` / `decode(`) and check them;
  - functions over 80 lines (from the `fn` line to its closing brace), listed longest first.
"""

import re
import subprocess
import sys
from collections import defaultdict

LONG_FN = 80
STEP_WORDS = re.compile(r"Plan|^Step|Decided|Decision|Soft")
FN_RE = re.compile(
    r"^\s*(?:pub(?:\([^)]*\))?\s+)?(?:const\s+)?(?:async\s+)?(?:unsafe\s+)?(?:extern\s+\"[^\"]*\"\s+)?fn\s+([A-Za-z_][A-Za-z0-9_]*)"
)
TYPE_RE = re.compile(
    r"^\s*(?:pub(?:\([^)]*\))?\s+)?(struct|enum|type)\s+([A-Za-z_][A-Za-z0-9_]*)"
)


def git(*args):
    return subprocess.run(["git", *args], check=True, capture_output=True, text=True).stdout


def files_at(rev, prefix):
    out = git("ls-tree", "-r", "--name-only", rev, prefix)
    return [f for f in out.splitlines() if f.endswith(".rs")]


def blank_code(text):
    """`text` with comments, strings and char literals replaced by spaces (newlines kept),
    so braces can be matched."""
    out = []
    i, n = 0, len(text)
    while i < n:
        c = text[i]
        if text.startswith("//", i):
            j = text.find("\n", i)
            j = n if j < 0 else j
            out.append(" " * (j - i))
            i = j
        elif text.startswith("/*", i):
            depth, j = 1, i + 2
            while j < n and depth:
                if text.startswith("/*", j):
                    depth, j = depth + 1, j + 2
                elif text.startswith("*/", j):
                    depth, j = depth - 1, j + 2
                else:
                    j += 1
            out.append(re.sub(r"[^\n]", " ", text[i:j]))
            i = j
        elif c == "r" and re.match(r'r#*"', text[i:]) and not (i and (text[i - 1].isalnum() or text[i - 1] == "_")):
            hashes = re.match(r"r(#*)\"", text[i:]).group(1)
            close = '"' + hashes
            j = text.find(close, i + 2 + len(hashes))
            j = n if j < 0 else j + len(close)
            out.append(re.sub(r"[^\n]", " ", text[i:j]))
            i = j
        elif c == '"':
            j = i + 1
            while j < n and text[j] != '"':
                j += 2 if text[j] == "\\" else 1
            j += 1
            out.append(re.sub(r"[^\n]", " ", text[i:j]))
            i = j
        elif c == "'":
            m = re.match(r"'(\\(?:u\{[0-9a-fA-F]+\}|x[0-9a-fA-F]{2}|.)|[^\\'])'", text[i:])
            if m:
                out.append(" " * len(m.group(0)))
                i += len(m.group(0))
            else:  # a lifetime
                out.append(c)
                i += 1
        else:
            out.append(c)
            i += 1
    return "".join(out)


def close_of(code, start):
    """Index of the brace closing the one at `start`."""
    depth = 0
    for j in range(start, len(code)):
        if code[j] == "{":
            depth += 1
        elif code[j] == "}":
            depth -= 1
            if depth == 0:
                return j
    return len(code) - 1


def production(path, text):
    """The code of `text` without its test modules (blanked), or None for a test file."""
    if path.endswith("/tests.rs") or "/tests/" in path:
        return None
    code = blank_code(text)
    for m in re.finditer(r"#\[cfg\(test\)\]\s*(?:pub(?:\([^)]*\))?\s+)?mod\s+\w+\s*\{", code):
        open_at = m.end() - 1
        end = close_of(code, open_at)
        code = code[: m.start()] + re.sub(r"[^\n]", " ", code[m.start() : end + 1]) + code[end + 1 :]
    return code


def line_of(code, at):
    return code.count("\n", 0, at) + 1


def measure(rev):
    lines = defaultdict(int)
    error_types, string_variants, step_types, loaders, long_fns = [], [], [], [], []
    src = files_at(rev, "src")
    for path in src + files_at(rev, "python/src"):
        text = git("show", f"{rev}:{path}")
        if path.startswith("src/"):
            parts = path.split("/")
            lines[parts[1] + "/" if len(parts) > 2 else "(root files)"] += text.count("\n")
        code = production(path, text)
        if code is None:
            continue
        if path.startswith("python/src/"):
            if re.search(r"\bdecode\(", code) and re.search(r"check", code):
                loaders.append(path)
            continue
        rows = code.split("\n")
        offsets = [0]
        for r in rows:
            offsets.append(offsets[-1] + len(r) + 1)
        for no, row in enumerate(rows):
            t = TYPE_RE.match(row)
            if t:
                kind, name = t.groups()
                if name.endswith("Error") and kind in ("struct", "enum"):
                    error_types.append(f"{path}:{name}")
                    if kind == "enum":
                        brace = code.find("{", offsets[no])
                        body = code[brace + 1 : close_of(code, brace)]
                        string_variants += [f"{name}::{v}" for v in string_carrying(body)]
                if (path.startswith("src/mpc/") or path.startswith("src/milp/")) and STEP_WORDS.search(name):
                    step_types.append(name)
            f = FN_RE.match(row)
            if f:
                # The body's brace: the first `{` after the signature that is not inside
                # parentheses or angle brackets (a `;` first means no body).
                j, depth = offsets[no] + len(row) - len(row.lstrip()), 0
                while j < len(code):
                    ch = code[j]
                    if ch in "(<[":
                        depth += 1
                    elif ch in ")>]":
                        depth -= 1 if ch != ">" or code[j - 1] != "-" else 0
                    elif ch == ";" and depth <= 0:
                        j = -1
                        break
                    elif ch == "{" and depth <= 0:
                        break
                    j += 1
                if j < 0 or j >= len(code):
                    continue
                end = close_of(code, j)
                length = line_of(code, end) - (no + 1) + 1
                if length > LONG_FN:
                    long_fns.append((length, f"{path}:{no + 1} {f.group(1)}"))
                if path != "src/syntax/mod.rs" and re.search(r"syntax::decode\(|\bdecode\(", code[j:end]) and "check" in code[j:end]:
                    loaders.append(f"{path}:{no + 1} {f.group(1)}")
    return dict(
        lines=lines,
        error_types=error_types,
        string_variants=string_variants,
        step_types=sorted(set(step_types)),
        loaders=loaders,
        long_fns=sorted(long_fns, reverse=True),
    )


def string_carrying(body):
    """Variants of an enum body (blanked code) with a `String` field."""
    out, depth, i = [], 0, 0
    current, fields = None, []
    for m in re.finditer(r"[{}()\[\]<>,]|#\s*\[|[A-Za-z_][A-Za-z0-9_]*", body):
        tok = m.group(0)
        if tok.startswith("#"):
            depth += 1  # the attribute's `[` .. `]`
            continue
        if tok in "{([<":
            depth += 1
        elif tok in "})]>":
            if not (tok == ">" and body[m.start() - 1] == "-"):
                depth -= 1
        elif tok == ",":
            if depth == 0:
                current = None
        elif depth == 0 and current is None:
            current = tok
        elif depth > 0 and current is not None and tok == "String":
            if not out or out[-1] != current:
                out.append(current)
    return out


def main():
    revs = sys.argv[1:] or ["bcfabab", "HEAD"]
    shapes = {r: measure(r) for r in revs}
    mods = sorted(set().union(*(s["lines"] for s in shapes.values())))
    print("| measure | " + " | ".join(f"`{r}`" for r in revs) + " |")
    print("|---|" + "---:|" * len(revs))
    for m in mods:
        print(f"| lines `src/{m}` |" if m != "(root files)" else "| lines `src/*.rs` |", " | ".join(f"{shapes[r]['lines'].get(m, 0):,}" for r in revs), "|")
    print("| lines `src/` total |", " | ".join(f"{sum(shapes[r]['lines'].values()):,}" for r in revs), "|")
    for key, label in [
        ("error_types", "error types (`*Error` enums and structs)"),
        ("string_variants", "`String`-carrying error variants"),
        ("step_types", "step/plan types (`src/mpc`, `src/milp`)"),
        ("loaders", "spec loaders (decode + check)"),
        ("long_fns", f"functions over {LONG_FN} lines"),
    ]:
        print(f"| {label} |", " | ".join(str(len(shapes[r][key])) for r in revs), "|")
    for r in revs:
        s = shapes[r]
        print(f"\n## {r}")
        print("step/plan types:", ", ".join(s["step_types"]))
        print("spec loaders:", ", ".join(s["loaders"]))
        print("String-carrying error variants:", ", ".join(s["string_variants"]))
        print("functions over", LONG_FN, "lines:")
        for length, where in s["long_fns"]:
            print(f"  {length:4} {where}")


if __name__ == "__main__":
    main()

#!/usr/bin/env python3
"""Lists the C++ functions of the tree by length (lines from the name to the closing brace).

docs/STYLE.md asks for short functions: about 120 lines at most in model/, server/ and client/,
about 150 in tools/. This scan finds the function bodies of .cpp / .hpp / .h files by matching
braces after comments, strings and preprocessor lines are blanked out, so it needs no compiler
and no build. A lambda counts as part of the function it is written in; a lambda or initializer
at namespace scope is not a function. Macro bodies such as TEST(Suite, Name) are listed under
the macro's text.

  tools/function_lengths.py                      # every function, longest first
  tools/function_lengths.py --max 120 --max-tools 150 model server client tools
  tools/function_lengths.py --top 20 tests

With --max it lists only the functions over the limit and exits 1 when there are any.
"""

import argparse
import os
import re
import sys

SOURCE_SUFFIXES = (".cpp", ".cc", ".hpp", ".h")
DEFAULT_ROOTS = ("model", "server", "client", "tools", "proto", "python")
SKIP_DIRS = {"build", ".git", "third_party", "_deps"}


def blank_non_code(text):
    """Returns `text` with comments, string and char literals and preprocessor lines replaced
    by spaces (newlines kept, so line numbers stay)."""
    out = []
    i, n = 0, len(text)
    at_line_start = True
    while i < n:
        c = text[i]
        if c == "\n":
            out.append(c)
            i += 1
            at_line_start = True
            continue
        if at_line_start and c in " \t":
            out.append(c)
            i += 1
            continue
        if at_line_start and c == "#":
            # A preprocessor line, with its continuations.
            while i < n and text[i] != "\n":
                if text[i] == "\\" and i + 1 < n and text[i + 1] == "\n":
                    out.append(" \n")
                    i += 2
                    continue
                out.append(" ")
                i += 1
            continue
        at_line_start = False
        if text.startswith("//", i):
            while i < n and text[i] != "\n":
                out.append(" ")
                i += 1
            continue
        if text.startswith("/*", i):
            end = text.find("*/", i + 2)
            end = n if end < 0 else end + 2
            out.append(re.sub(r"[^\n]", " ", text[i:end]))
            i = end
            continue
        raw = re.match(r'(?:u8|u|U|L)?R"([^ ()\\\t\n]{0,16})\(', text[i:i + 24])
        if raw and (i == 0 or not (text[i - 1].isalnum() or text[i - 1] == "_")):
            close = ")" + raw.group(1) + '"'
            end = text.find(close, i + raw.end())
            end = n if end < 0 else end + len(close)
            out.append(re.sub(r"[^\n]", " ", text[i:end]))
            i = end
            continue
        if c == '"' or (c == "'" and not (i > 0 and text[i - 1].isalnum())):
            # A string or char literal (a ' after a digit or letter is a digit separator).
            j = i + 1
            while j < n and text[j] != c and text[j] != "\n":
                j += 2 if text[j] == "\\" else 1
            j = min(j + 1, n)
            out.append(re.sub(r"[^\n]", " ", text[i:j]))
            i = j
            continue
        out.append(c)
        i += 1
    return "".join(out)


SCOPE_KEYWORDS = re.compile(r"\b(namespace|class|struct|union|enum)\b")
NAME_BEFORE_PAREN = re.compile(r"((?:[A-Za-z_~][\w]*\s*(?:<[^()]*?>)?\s*::\s*)*(?:operator\s*[^\s(]+|~?[A-Za-z_]\w*))\s*$")


def classify(header):
    """What the text before a '{' opens: ('scope', None), ('function', name) or ('other', None)."""
    h = " ".join(header.split())
    if not h:
        return "other", None
    if h.startswith("extern") and h.endswith("C") or re.match(r"^(inline\s+)?namespace\b", h):
        return "scope", None
    if "(" not in h:
        # class / struct / enum bodies, or a braced initializer.
        if SCOPE_KEYWORDS.search(h) and "=" not in h:
            return "scope", None
        return "other", None
    before_paren = h[: h.index("(")]
    if SCOPE_KEYWORDS.match(h.lstrip()) and "=" not in before_paren and "template" not in before_paren[:8]:
        # `struct X : Base<f(y)>` is rare; `struct X {` has no '(' and is handled above.
        return "scope", None
    if "=" in before_paren and "operator" not in before_paren:
        return "other", None  # a variable initialised with a lambda or a call
    if re.search(r"\[[^\]]*\]\s*$", before_paren):
        return "other", None  # a lambda at namespace scope
    m = NAME_BEFORE_PAREN.search(before_paren)
    if not m:
        return "other", None
    name = re.sub(r"\s+", "", m.group(1))
    if name in ("if", "for", "while", "switch", "catch", "return", "sizeof", "decltype", "alignas"):
        return "other", None
    if re.fullmatch(r"[A-Z][A-Z0-9_]*", name):
        # A macro such as TEST(Suite, Name): name it with its arguments.
        args = h[h.index("(") + 1: h.index(")")] if ")" in h else ""
        name = name + "(" + ",".join(a.strip() for a in args.split(",")) + ")"
    return "function", name


def functions_in(path):
    """Yields (name, first line, last line) of each function body in the file."""
    with open(path, encoding="utf-8", errors="replace") as f:
        code = blank_non_code(f.read())
    stack = []  # per open brace: kind ('scope', 'function', 'other', 'inner')
    header_start = 0
    starts = {}  # depth of a function's brace -> (name, line)
    line = 1
    line_of = []
    for ch in code:
        line_of.append(line)
        if ch == "\n":
            line += 1
    for i, ch in enumerate(code):
        if ch == "{":
            if any(k in ("function", "other", "inner") for k in stack):
                stack.append("inner")
            else:
                kind, name = classify(code[header_start:i])
                stack.append(kind)
                if kind == "function":
                    stripped = code[header_start:i]
                    paren = stripped.find("(")
                    name_pos = header_start + (paren if paren >= 0 else 0)
                    starts[len(stack)] = (name, line_of[name_pos])
            header_start = i + 1
        elif ch == "}":
            if stack:
                depth = len(stack)
                kind = stack.pop()
                if kind == "function" and depth in starts:
                    name, first = starts.pop(depth)
                    yield name, first, line_of[i]
            header_start = i + 1
        elif ch == ";":
            if not any(k in ("function", "other", "inner") for k in stack):
                header_start = i + 1
        elif ch == ":" and not stack_is_code(stack):
            # `public:` / `private:` inside a class end the header before them.
            rest = code[header_start:i].strip()
            if rest in ("public", "private", "protected"):
                header_start = i + 1


def stack_is_code(stack):
    return any(k in ("function", "other", "inner") for k in stack)


def source_files(roots):
    for root in roots:
        if os.path.isfile(root):
            yield root
            continue
        for dirpath, dirnames, filenames in os.walk(root):
            dirnames[:] = sorted(d for d in dirnames if d not in SKIP_DIRS and not d.startswith("build"))
            for name in sorted(filenames):
                if name.endswith(SOURCE_SUFFIXES):
                    yield os.path.join(dirpath, name)


def in_tools(path):
    parts = os.path.normpath(path).split(os.sep)
    return "tools" in parts


def main():
    parser = argparse.ArgumentParser(
        description="List C++ functions by length (lines from the name to the closing brace), "
        "longest first. docs/STYLE.md: <= ~120 lines in model/, server/, client/; <= ~150 in tools/.")
    parser.add_argument("paths", nargs="*",
                        help="files or directories to scan (default: %s, those that exist)" % " ".join(DEFAULT_ROOTS))
    parser.add_argument("--max", type=int, metavar="N",
                        help="list only functions longer than N lines; exit 1 if there are any")
    parser.add_argument("--max-tools", type=int, metavar="N",
                        help="the limit for files under a tools/ directory (default: --max)")
    parser.add_argument("--top", type=int, metavar="K", help="list only the K longest")
    args = parser.parse_args()
    roots = args.paths or [r for r in DEFAULT_ROOTS if os.path.exists(r)]
    rows = []
    for path in source_files(roots):
        for name, first, last in functions_in(path):
            rows.append((last - first + 1, path, first, name))
    rows.sort(key=lambda r: (-r[0], r[1], r[2]))
    if args.max is not None:
        tools_max = args.max_tools if args.max_tools is not None else args.max
        rows = [r for r in rows if r[0] > (tools_max if in_tools(r[1]) else args.max)]
    if args.top is not None:
        rows = rows[: args.top]
    for length, path, first, name in rows:
        print("%5d  %s:%d  %s" % (length, path, first, name))
    if args.max is not None and rows:
        print("%d function(s) over the limit" % len(rows), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Guards on mission TOML text that must run before ``tomllib`` sees it, and key lookup by position.

``tomllib`` recurses once per level of nested arrays and inline tables (a few thousand levels
raise ``RecursionError``) and takes time quadratic in the parts of a dotted key (40 000 parts:
half a minute). ``structure_problem`` walks the text once with a tokenizer that knows TOML's
strings and comments, and reports the first value nested deeper than ``MAX_NESTING`` or the
first key of more than ``MAX_KEY_PARTS`` parts, with the dotted key it belongs to. ``key_at``
names the key being written at the end of a text prefix, so a byte that is not UTF-8 or a TOML
syntax error can be reported against its key.

The tokenizer is not a TOML parser: on text that is not TOML it still returns, and ``tomllib``
gives the error. Comma-separated integers are one token, so the cell arrays that make up most of
a large mission cost a few tokens per cell.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

#: Deepest nesting of arrays and inline tables in a value; a mission needs 2 (``[[x, y], ...]``).
MAX_NESTING = 8
#: Most parts of a dotted key or table header; a mission needs 3 (``map.origin.lat_deg``).
MAX_KEY_PARTS = 8

_TOKEN = re.compile(
    r"""
      (?P<ws>[ \t\r]+)
    | (?P<nl>\n)
    | (?P<comment>\#[^\n]*)
    | (?P<integers>[0-9]+(?:[ \t\r]*,[ \t\r]*[0-9]+)+)
    | (?P<name>
          \"\"\"(?:\\[\s\S]|[^\\])*?\"\"\"(?:\"\"?)?
        | '''[\s\S]*?'''(?:''?)?
        | "(?:\\.|[^"\\\n])*"
        | '[^'\n]*'
        | [^\s"'\#\[\]{}=.,]+
      )
    | (?P<punct>[\[\]{}=.,])
    | (?P<other>.)
    """,
    re.VERBOSE,
)


@dataclass
class _Scan:
    """Where the tokenizer is: the current table, the key being assigned, the value's depth."""

    table: str = ""
    key: list[str] = field(default_factory=list)
    mode: str = "line"  # line | header | after-header | key | value
    header: list[str] = field(default_factory=list)
    header_is_array: bool = False
    array_tables: dict[str, int] = field(default_factory=dict)
    depth: int = 0
    run: int = 0
    last: str = ""

    def dotted(self) -> str:
        key = ".".join(self.key[:MAX_KEY_PARTS])
        if len(self.key) > MAX_KEY_PARTS:
            key += "..."
        return f"{self.table}.{key}" if self.table and key else self.table or key

    def end_header(self) -> None:
        name = ".".join(self.header)
        if self.header_is_array:
            self.array_tables[name] = self.array_tables.get(name, 0) + 1
        # Index every array-of-tables prefix with its latest element: map.areas[1].generator.
        shown = ""
        for k, part in enumerate(self.header):
            shown = f"{shown}.{part}" if shown else part
            count = self.array_tables.get(".".join(self.header[: k + 1]))
            if count:
                shown += f"[{count - 1}]"
        self.table, self.key, self.mode = shown, [], "after-header"


def _bare(token: str) -> str:
    return token[1:-1] if token[:1] in "\"'" else token


def _scan(text: str) -> tuple[_Scan, tuple[str, str] | None]:
    s = _Scan()
    for match in _TOKEN.finditer(text):
        kind, token = match.lastgroup, match.group()
        if kind in ("ws", "comment"):
            continue
        if kind in ("name", "integers"):
            s.run = s.run + 1 if s.last == "." else 1
            if s.mode == "line":
                s.mode, s.key = "key", [_bare(token)]
            elif s.mode == "key":
                s.key.append(_bare(token))
            elif s.mode == "header":
                s.header.append(_bare(token))
            if s.run > MAX_KEY_PARTS:
                if s.mode == "header":
                    s.table, s.key = "", s.header
                return s, (s.dotted(), f"dotted key has more than {MAX_KEY_PARTS} parts")
            if kind == "integers":
                s.run = 1  # after a comma, the last integer can only start a run
        elif token == "\n":
            if s.mode != "value" or s.depth == 0:
                s.mode, s.depth, s.key = "line", 0, []
        elif s.mode == "line" and token == "[":
            s.mode, s.header, s.header_is_array = "header", [], False
        elif s.mode == "header":
            if token == "[" and not s.header:
                s.header_is_array = True
            elif token == "]":
                s.end_header()
        elif s.mode == "key" and token == "=":
            s.mode, s.depth = "value", 0
        elif s.mode == "value" and token in "[{":
            s.depth += 1
            if s.depth > MAX_NESTING:
                return s, (s.dotted(), f"arrays and tables nest deeper than {MAX_NESTING} levels")
        elif s.mode == "value" and token in "]}":
            s.depth = max(0, s.depth - 1)
        s.last = token if kind == "punct" else kind or ""
    return s, None


def structure_problem(text: str) -> tuple[str, str] | None:
    """``(dotted key, reason)`` for nesting or a dotted key too deep for ``tomllib``, else None."""
    return _scan(text)[1]


def key_at(prefix: str) -> str:
    """The dotted key being written where ``prefix`` ends (the table's name between keys)."""
    return _scan(prefix)[0].dotted()

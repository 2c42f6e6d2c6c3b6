"""Run the README's Python example (the first ```python block after "## Python") as a user
would, from the repo root; its output files go to $SAFESPEC_README_OUT (a scratch directory) so
that the work tree stays clean. Used by python/ci.sh and the fresh-machine check."""

from __future__ import annotations

import os
import re
import sys


def main() -> None:
    # Import the installed package, not python/safespec/ beside this script (no native module).
    here = os.path.dirname(os.path.abspath(__file__))
    sys.path[:] = [p for p in sys.path if os.path.abspath(p or ".") != here]
    readme = open(sys.argv[1] if len(sys.argv) > 1 else "README.md", encoding="utf-8").read()
    section = readme.split("\n## Python\n", 1)[1]
    m = re.search(r"```python\n(.*?)```", section, re.S)
    if m is None:
        sys.exit("README.md: no ```python block under ## Python")
    code = m.group(1)
    out = os.environ.get("SAFESPEC_README_OUT")
    if out:
        code = code.replace('"cliff.json"', repr(os.path.join(out, "cliff.json")))
    exec(compile(code, "README.md (## Python)", "exec"), {"__name__": "__main__"})
    print("README example: ok")


if __name__ == "__main__":
    main()

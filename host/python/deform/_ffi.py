"""Loads libdeform through cffi's ABI mode: deform.h itself is the
declaration (comments and preprocessor lines cut), so the binding cannot
drift from the C API and nothing is compiled."""
import ctypes.util
import os
import re

import cffi

_HERE = os.path.dirname(os.path.abspath(__file__))
# In the source tree: host/python/deform/ -> host/deform.h, build/release/.
_TREE = os.path.normpath(os.path.join(_HERE, "..", "..", ".."))


def _first(paths):
    for p in paths:
        if p and os.path.isfile(p):
            return p
    return None


def header_path():
    """DF_HEADER, the copy installed with the package, or the source tree's."""
    p = _first([os.environ.get("DF_HEADER"), os.path.join(_HERE, "deform.h"),
                os.path.join(_TREE, "host", "deform.h")])
    if not p:
        raise ImportError("deform: deform.h not found (set DF_HEADER)")
    return p


def library_candidates():
    """DF_LIBRARY, the source tree's release build, then the system's
    (ldconfig's, or the loader's own search: LD_LIBRARY_PATH, /usr/local/lib)."""
    env = os.environ.get("DF_LIBRARY")
    if env:
        return [env]  # named on purpose: no silent fallback to another build
    tree = os.path.join(_TREE, "build", "release", "libdeform.so")
    return [p for p in (tree if os.path.isfile(tree) else None, ctypes.util.find_library("deform"), "libdeform.so.1")
            if p]


def declarations(text):
    """deform.h as cffi's cdef reads it, and its numeric #defines."""
    text = re.sub(r"/\*.*?\*/", " ", text, flags=re.S)
    text = re.sub(r"//[^\n]*", "", text)
    lines, constants, skip = [], {}, 0
    for line in text.split("\n"):
        s = line.strip()
        if s.startswith("#"):
            words = s[1:].split(None, 2)
            if words and words[0] in ("ifdef", "ifndef", "if"):
                skip += words[0] == "ifdef" and words[1:2] == ["__cplusplus"] or skip > 0
            elif words and words[0] == "endif" and skip:
                skip -= 1
            elif words and words[0] == "define" and len(words) == 3 and "(" not in words[1]:
                value = _constant(words[2])
                if value is not None:
                    constants[words[1]] = value
            continue
        if not skip:
            lines.append(line)
    return "\n".join(lines), constants


def _constant(expr):
    expr = re.sub(r"\((?:u?int\d+_t|size_t|double)\)", "", expr)
    expr = re.sub(r"\b(0x[0-9a-fA-F]+|\d+)[uUlL]+\b", r"\1", expr)
    if not re.fullmatch(r"[0-9a-fA-FxX.eE+\-*/<>()| \t]+", expr):
        return None
    try:
        return eval(expr, {"__builtins__": {}})  # digits and operators only (checked above)
    except Exception:  # e.g. a macro naming another macro
        return None


ffi = cffi.FFI()
with open(header_path(), encoding="utf-8") as f:
    _cdef, CONSTANTS = declarations(f.read())
ffi.cdef(_cdef)

def _open():
    errors = []
    for path in library_candidates():
        try:
            return ffi.dlopen(path)
        except OSError as e:
            errors.append("%s: %s" % (path, e))
    raise ImportError("deform: libdeform not found (run `make`, or `make install`, or set DF_LIBRARY):\n  " +
                      "\n  ".join(errors))


lib = _open()

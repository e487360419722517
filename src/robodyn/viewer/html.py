"""The self-contained HTML file: template, the viewer's script, three.js and the scene data inlined.

three.js (MIT, vendor/LICENSE.three) is shipped as its unmodified ES module build
(vendor/three.module.min.js); it is turned into a classic script when a page is written, so
that the file opens from disk with no server, no module loading and no network.
"""

from __future__ import annotations

import base64
import json
import os
import re
from functools import lru_cache
from importlib import resources
from pathlib import Path

import numpy as np

from .._files import atomic_write_text
from ..errors import DataError

Array = np.ndarray
_DTYPES = {np.dtype(np.float32): "f32", np.dtype(np.int32): "i32", np.dtype(np.uint32): "u32"}


def _resource(name: str) -> str:
    return (resources.files("robodyn.viewer") / name).read_text(encoding="utf-8")


@lru_cache(maxsize=1)
def three_script() -> str:
    """three.js as a classic script that defines the global THREE (from the module's export list)."""
    src = _resource("vendor/three.module.min.js")
    match = re.search(r"export\s*\{([^}]*)\}\s*;?\s*$", src)
    if match is None:
        raise DataError("robodyn.viewer: vendor/three.module.min.js has no trailing export list")
    pairs = []
    for item in match.group(1).split(","):
        local, _, exported = item.strip().partition(" as ")
        pairs.append(f"{(exported or local).strip()}:{local.strip()}")
    body = src[: match.start()]
    return "var THREE=(function(){\"use strict\";\n" + body + "\nreturn{" + ",".join(pairs) + "};})();"


def packed(a: Array, dtype=np.float32) -> dict:
    """An array as {"b64", "dtype"}: its little-endian bytes in base64 (the page decodes it)."""
    arr = np.ascontiguousarray(np.asarray(a, dtype=dtype)).astype(np.dtype(dtype).newbyteorder("<"), copy=False)
    return {"b64": base64.b64encode(arr.tobytes()).decode("ascii"), "dtype": _DTYPES[np.dtype(dtype)]}


def _script(text: str, what: str) -> str:
    """Script text checked to be safe inside <script> (no closing tag, no comment opener)."""
    low = text.lower()
    if "</script" in low or "<!--" in low:
        raise DataError(f"robodyn.viewer: {what} cannot be inlined (it holds '</script' or '<!--')")
    return text


def _html_text(text: str) -> str:
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")


def page(data: dict, title: str) -> str:
    """The HTML of a replay from its data (see app.js for the fields)."""
    text = _resource("template.html")
    blob = json.dumps(data, separators=(",", ":"), allow_nan=False).replace("<", "\\u003c")  # "<" only in strings
    parts = {"{{TITLE}}": _html_text(title), "{{DATA}}": blob, "{{THREE}}": _script(three_script(), "three.js"),
             "{{APP}}": _script(_resource("app.js"), "app.js")}
    return re.sub(r"\{\{(TITLE|DATA|THREE|APP)\}\}", lambda m: parts[m.group(0)], text)


def fixed_bytes() -> int:
    """Bytes of a page without its scene data (template, viewer script, three.js)."""
    return len(_resource("template.html")) + len(three_script()) + len(_resource("app.js"))


def write_page(path: str | os.PathLike, data: dict, title: str) -> Path:
    """Write the page atomically; the file's path."""
    path = Path(path)
    if path.suffix.lower() not in (".html", ".htm"):
        raise DataError(f"an animation is an .html file, got {str(path)!r}")
    return atomic_write_text(path, page(data, title))

"""A minimal element tree with line numbers, parsed safely with defusedxml.

Entity declarations (billion laughs), external entities and external DTDs are refused: the
parser raises instead of expanding them.
"""

from __future__ import annotations

import re
import xml.sax
import xml.sax.handler
import xml.sax.xmlreader
from dataclasses import dataclass, field

import defusedxml
import defusedxml.sax


@dataclass
class Element:
    tag: str
    attrib: dict[str, str]
    line: int
    children: list[Element] = field(default_factory=list)

    def find(self, tag: str) -> Element | None:
        for c in self.children:
            if c.tag == tag:
                return c
        return None

    def findall(self, tag: str) -> list[Element]:
        return [c for c in self.children if c.tag == tag]

    def get(self, key: str, default: str | None = None) -> str | None:
        return self.attrib.get(key, default)


class _Builder(xml.sax.handler.ContentHandler):
    def __init__(self) -> None:
        super().__init__()
        self.stack: list[Element] = []
        self.root: Element | None = None
        self.locator = None

    def setDocumentLocator(self, locator: xml.sax.xmlreader.Locator) -> None:
        self.locator = locator

    def startElement(self, name: str, attrs: xml.sax.xmlreader.AttributesImpl) -> None:
        line = self.locator.getLineNumber() if self.locator else 0
        el = Element(name, dict(attrs.items()), line)
        if self.stack:
            self.stack[-1].children.append(el)
        else:
            self.root = el
        self.stack.append(el)

    def endElement(self, name: str) -> None:
        self.stack.pop()


class XMLParseError(ValueError):
    def __init__(self, message: str, line: int | None = None) -> None:
        super().__init__(message)
        self.line = line


_DECLARED_ENCODING = re.compile(r"""^(\s*<\?xml\b[^>]*?\bencoding\s*=\s*)(["'])[^"']*\2""")


def parse_xml(text: str | bytes) -> Element:
    """Parse XML into an Element tree; raises XMLParseError (with a line when known).

    Bytes are decoded by the parser as their XML declaration (or byte-order mark) says; text is
    already decoded, so its declared encoding is replaced by UTF-8, the encoding it is passed in.
    """
    handler = _Builder()
    if isinstance(text, str):
        data = _DECLARED_ENCODING.sub(r"\1\2UTF-8\2", text.lstrip("\ufeff"), count=1).encode("utf-8")
    else:
        data = bytes(text)
    try:
        defusedxml.sax.parseString(data, handler, forbid_dtd=False, forbid_entities=True, forbid_external=True)
    except defusedxml.EntitiesForbidden as e:
        raise XMLParseError(f"refused: XML entity declaration {e.name!r} (entity expansion is not allowed)") from None
    except defusedxml.ExternalReferenceForbidden as e:
        raise XMLParseError(f"refused: external reference {e.sysid!r} (external entities are not allowed)") from None
    except defusedxml.DTDForbidden:
        raise XMLParseError("refused: DTD declarations are not allowed") from None
    except xml.sax.SAXParseException as e:
        raise XMLParseError(f"malformed XML: {e.getMessage()} (column {e.getColumnNumber()})", e.getLineNumber()) from None
    except LookupError as e:  # an encoding the parser does not know (and not a KeyError from elsewhere)
        if isinstance(e, KeyError) or "encoding" not in str(e):
            raise
        raise XMLParseError(f"unsupported encoding in the XML declaration ({e})") from None
    if handler.root is None:
        raise XMLParseError("empty XML document")
    return handler.root

"""An episode replay as one self-contained web page: the trace embedded as JSON, drawn by the page's
own script on a canvas (no network, no external files). See :mod:`interpomdp.eval.trace` for the
trace it reads.

The page trusts nothing in the trace: its Content-Security-Policy runs only the page's own script and
style (by their SHA-256), the script inserts every string of the trace as text, and the embedded JSON
carries no ``<``, ``>`` or ``&`` that the HTML parser could read as markup."""

from __future__ import annotations

import base64
import hashlib
import json
import logging
import re
from importlib import resources
from pathlib import Path

from interpomdp.errors import ConfigError

log = logging.getLogger(__name__)

PLACEHOLDER = "/*TRACE*/"
POLICY = "/*POLICY*/"
# the same characters, escaped as JSON reads them: nothing the HTML parser sees as markup, and no
# line separators that older JavaScript parsers end a line at
_UNSAFE = {"<": "\\u003c", ">": "\\u003e", "&": "\\u0026", "\u2028": "\\u2028", "\u2029": "\\u2029"}


def embedded_json(value) -> str:
    """``value`` as JSON that is safe inside a ``<script type="application/json">`` element."""
    return re.sub("[<>&\u2028\u2029]", lambda m: _UNSAFE[m.group()],
                  json.dumps(value, separators=(",", ":"), allow_nan=False))


def _sha256(text: str) -> str:
    return "'sha256-" + base64.b64encode(hashlib.sha256(text.encode("utf-8")).digest()).decode() + "'"


def _inline(template: str, tag: str) -> str:
    """The text of the template's one ``<tag>`` element without attributes."""
    return template.split(f"<{tag}>", 1)[1].split(f"</{tag}>", 1)[0]


def replay_html(trace: dict) -> str:
    """The page for ``trace`` (``{"header", "events", "result"}`` as a trace reader returns it)."""
    template = resources.files("interpomdp.viz").joinpath("replay.html").read_text(encoding="utf-8")
    policy = (f"default-src 'none'; script-src {_sha256(_inline(template, 'script'))}; "
              f"style-src {_sha256(_inline(template, 'style'))}; img-src data:; base-uri 'none'; "
              "form-action 'none'")
    return template.replace(POLICY, policy, 1).replace(PLACEHOLDER, embedded_json(trace), 1)


def write_replay(trace: dict, out: str | Path) -> Path:
    out = Path(out)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(replay_html(trace), encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"{out}: cannot write the replay ({exc.strerror or exc})") from None
    log.info("replay of %s written to %s", trace["header"]["house"], out)
    return out

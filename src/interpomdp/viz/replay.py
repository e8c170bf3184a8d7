"""An episode replay as one self-contained web page: the trace embedded as JSON, drawn by the page's
own script on a canvas (no network, no external files). See :mod:`interpomdp.eval.trace` for the
trace it reads."""

from __future__ import annotations

import json
import logging
from importlib import resources
from pathlib import Path

from interpomdp.errors import ConfigError

log = logging.getLogger(__name__)

PLACEHOLDER = "/*TRACE*/"


def replay_html(trace: dict) -> str:
    """The page for ``trace`` (``{"header", "events", "result"}`` as a trace reader returns it)."""
    template = resources.files("interpomdp.viz").joinpath("replay.html").read_text(encoding="utf-8")
    data = json.dumps(trace, separators=(",", ":"))
    # inside <script>, "</" could end the element early; "<\/" is the same string to JSON
    return template.replace(PLACEHOLDER, data.replace("</", "<\\/"))


def write_replay(trace: dict, out: str | Path) -> Path:
    out = Path(out)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(replay_html(trace), encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"{out}: cannot write the replay ({exc.strerror or exc})") from None
    log.info("replay of %s written to %s", trace["header"]["house"], out)
    return out

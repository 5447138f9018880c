"""A scene as one self-contained HTML file, or live on a local meshcat server.

:func:`write_html` needs no server: a recording window takes the place of meshcat's ZeroMQ
connection and hands every command to meshcat-server's own handler
(:meth:`meshcat.servers.zmqserver.ZMQWebSocketBridge.handle_zmq`), whose ``get_scene`` reply is
meshcat's static export: the viewer's JavaScript inlined and every drawing command embedded as a
``data:`` URL, so the page opens from disk with no network at all.  :func:`serve` starts
meshcat-server (bound to 127.0.0.1) and draws the same scene into it.
"""

from __future__ import annotations

import html
import logging
import time
from pathlib import Path
from typing import Any

from ompl_tamp.viewer.meshcat_scene import ViewerOptions, draw_scene
from ompl_tamp.viewer.scene import ArmScene

__all__ = ["scene_html", "serve", "write_html"]

log = logging.getLogger(__name__)


class _RecordingWindow:
    """Stands in for :class:`meshcat.visualizer.ViewerWindow`: commands go to meshcat-server's
    scene-tree logic in this process instead of over ZeroMQ."""

    def __init__(self) -> None:
        from meshcat.servers.tree import SceneTree

        self.tree = SceneTree()
        self.replies: list[bytes] = []
        self.zmq_socket = self  # handle_zmq replies through self.zmq_socket.send

    # the parts of ZMQWebSocketBridge that handle_zmq uses
    def send(self, message: Any) -> None:
        if isinstance(message, bytes):
            self.replies.append(message)
            return
        import umsgpack

        data = message.lower()
        self._handle([data["type"].encode(), data["path"].encode(), umsgpack.packb(data)])

    def forward_to_websockets(self, frames: list[bytes]) -> None:
        """No browser is connected while recording."""

    def _handle(self, frames: list[bytes]) -> bytes:
        from meshcat.servers.zmqserver import ZMQWebSocketBridge

        self.replies.clear()
        ZMQWebSocketBridge.handle_zmq(self, frames)  # type: ignore[arg-type]
        reply = self.replies[-1] if self.replies else b""
        if reply.startswith(b"error"):
            raise RuntimeError(f"meshcat rejected a command: {reply.decode()}")
        return reply

    def get_scene(self) -> str:
        return self._handle([b"get_scene"]).decode("utf-8")


def _caption(scene: ArmScene, notes: list[str]) -> str:
    lines = [f"<b>{html.escape(scene.title)}</b>: {scene.duration:.2f} s of motion"]
    lines += [html.escape(n) for n in notes]
    lines.append("Animations &gt; default: play, pause, time slider (s)")
    return (
        '<div id="ompl-tamp-caption" style="position:fixed;left:8px;bottom:8px;font:12px sans-serif;'
        'background:rgba(255,255,255,0.8);padding:4px 6px;border-radius:3px;z-index:10">'
        + "<br>".join(lines)
        + "</div>"
    )


def scene_html(scene: ArmScene, options: ViewerOptions | None = None) -> str:
    """The self-contained HTML page of ``scene`` (meshcat's static export plus a caption)."""
    import meshcat

    window = _RecordingWindow()
    vis = meshcat.Visualizer(window=window)
    notes = draw_scene(vis, scene, options)
    page = vis.static_html()
    page = page.replace("<title>MeshCat</title>", f"<title>{html.escape(scene.title)}</title>", 1)
    head, sep, tail = page.rpartition("</body>")
    return head + _caption(scene, notes) + sep + tail


def write_html(scene: ArmScene, path: str | Path, options: ViewerOptions | None = None) -> Path:
    """Write :func:`scene_html` to ``path``; returns the path."""
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(scene_html(scene, options), encoding="utf-8")
    log.info("viewer page written to %s (%.1f MB)", out, out.stat().st_size / 1e6)
    return out


def serve(scene: ArmScene, options: ViewerOptions | None = None, ready: Any = None, stop: Any = None) -> None:
    """Start meshcat-server on 127.0.0.1, draw ``scene`` into it and keep it running.

    ``ready(url)`` is called once the scene is drawn (default: log the URL); the call returns
    when ``stop()`` becomes true (default: never; Ctrl-C ends it) and the server is stopped.
    """
    import meshcat

    vis = meshcat.Visualizer()  # starts meshcat-server as a subprocess, bound to 127.0.0.1
    try:
        notes = draw_scene(vis, scene, options)
        for note in notes:
            log.info("%s", note)
        url = vis.url()
        if ready is not None:
            ready(url)
        else:
            log.warning("viewer at %s (Ctrl-C stops it)", url)
        while stop is None or not stop():
            time.sleep(0.2)
    finally:
        proc = getattr(vis.window, "server_proc", None)
        if proc is not None:
            proc.kill()
            proc.wait()

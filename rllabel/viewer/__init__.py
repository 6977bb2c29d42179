"""The web viewer (``rllabel view``): recorded or live rollouts of one scene, played in a browser with viser."""

from rllabel.viewer.playback import MethodTrack, Playback, from_eval_dir, run_live

__all__ = ["MethodTrack", "Playback", "from_eval_dir", "run_live", "serve"]


def serve(*args, **kwargs):
    """Start a :class:`rllabel.viewer.app.LabelViewer` (imports viser only when a server is wanted)."""
    from rllabel.viewer.app import LabelViewer

    return LabelViewer(*args, **kwargs)

"""Fast frames: repaint only what changed over cached backgrounds; a full draw only when the view changes."""

from __future__ import annotations

from collections.abc import Sequence

from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.transforms import Bbox, TransformedBbox


class Blitter:
    """Draws a figure in layers: the frame (ticks, labels, legend: a full draw), `slow` artists in `axes` that
    change now and then (the map), `moving` artists in `axes` that change every frame (robots, rays), and an
    `overlay` in a band of the figure (a status line).

    A full draw paints the frame and keeps a copy of the axes; a change to the slow layer repaints it over that
    copy and keeps a second copy; every frame restores the second copy and repaints the moving artists. Any
    full draw (a resize, a zoom from the toolbar, `invalidate`) starts over. A canvas that cannot blit gets a
    full draw every frame.
    """

    def __init__(self, figure: Figure, axes: Axes, slow: Sequence[Artist], moving: Sequence[Artist],
                 overlay: Artist, overlay_band: tuple[float, float, float, float]) -> None:
        self.figure, self.axes = figure, axes
        self.slow, self.moving, self.overlay = list(slow), list(moving), overlay
        self._band = TransformedBbox(Bbox.from_bounds(*overlay_band), figure.transFigure)
        for artist in (*self.slow, *self.moving, overlay):
            artist.set_animated(True)  # left out of full draws: painted by the layers below
        self._renderer = None
        self._frame_copy = self._slow_copy = self._band_copy = None
        self._stale = True
        self._slow_stale = self._overlay_stale = False
        figure.canvas.mpl_connect("draw_event", self._on_draw)

    def invalidate(self) -> None:
        """The frame changed (view limits, layout): the next draw is a full draw."""
        self._stale = True

    def slow_changed(self) -> None:
        self._slow_stale = True

    def overlay_changed(self) -> None:
        self._overlay_stale = True

    def draw(self) -> None:
        """Show the current state of every artist on the canvas."""
        canvas = self.figure.canvas
        if self._stale or not self._can_blit():
            self._stale = False
            canvas.draw()  # _on_draw paints the layers
            return
        if self._slow_stale:
            canvas.restore_region(self._frame_copy)
            self._paint(self.slow, self._renderer)
            self._slow_copy = canvas.copy_from_bbox(self.axes.bbox)
            self._slow_stale = False
        canvas.restore_region(self._slow_copy)
        self._paint(self.moving, self._renderer)
        canvas.blit(self.axes.bbox)
        if self._overlay_stale:
            canvas.restore_region(self._band_copy)
            self._paint([self.overlay], self._renderer)
            self._overlay_stale = False
            canvas.blit(self._band)

    def _on_draw(self, event) -> None:
        """After any full draw (ours, a zoom, a resize, a savefig), paint the layers and keep fresh copies."""
        canvas, renderer = event.canvas, event.renderer
        keep = canvas.supports_blit
        if keep:
            self._renderer = renderer
            self._frame_copy = canvas.copy_from_bbox(self.axes.bbox)
            self._band_copy = canvas.copy_from_bbox(self._band)
        self._paint(self.slow, renderer)
        self._slow_stale = False
        if keep:
            self._slow_copy = canvas.copy_from_bbox(self.axes.bbox)
        self._paint([*self.moving, self.overlay], renderer)
        self._overlay_stale = False

    @staticmethod
    def _paint(artists: Sequence[Artist], renderer) -> None:
        for artist in sorted(artists, key=lambda a: a.get_zorder()):
            artist.draw(renderer)

    def _can_blit(self) -> bool:
        canvas = self.figure.canvas
        return self._renderer is not None and canvas.supports_blit and canvas.get_renderer() is self._renderer

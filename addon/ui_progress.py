"""A ProgressCallback that drives Blender's status-bar progress (``window_manager.progress_*``)."""


class WindowManagerProgress:
    """Context manager and ``ProgressCallback``: ``progress(fraction, stage)``.

    In background mode Blender ignores the progress calls; the stage text still goes to stdout
    when ``echo`` is true, so headless runs show where they are.
    """

    def __init__(self, window_manager, echo: bool = False):
        self.window_manager = window_manager
        self.echo = echo
        self._last_stage = None

    def __enter__(self):
        self.window_manager.progress_begin(0.0, 1.0)
        return self

    def __call__(self, fraction: float, stage: str) -> None:
        self.window_manager.progress_update(min(max(fraction, 0.0), 1.0))
        if self.echo and stage != self._last_stage:
            print(f"workface: {stage}", flush=True)
            self._last_stage = stage

    def __exit__(self, *exc):
        self.window_manager.progress_end()
        return False

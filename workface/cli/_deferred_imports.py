"""Heavy modules the command loads when a job uses them, not at start-up.

- ``import open3d`` imports ``open3d.visualization.draw_plotly``, which imports Plotly, Dash, Flask and IPython:
  0.5 to 1 s at the start of every command that detects or reconstructs, for a notebook viewer the command never
  opens. :func:`defer_open3d_plotting` makes that one module load on first use instead: until then it holds only
  its three functions that ``open3d.visualization`` takes (each loads the real module when called), and asking
  the module for anything else loads it too. Nothing of Open3D changes once it is loaded.
- numba's first kernel imports ``scipy.linalg.cython_blas`` to learn whether a BLAS is there, and with it the
  whole of ``scipy.linalg`` (0.15 to 0.3 s: its functions, SciPy's array API layer, ``numpy.testing``), which no
  kernel of the engine calls. :func:`defer_scipy_linalg` makes the package's own code run on first use: until
  then it holds only its submodules, which load as before (``cython_blas`` and ``cython_lapack`` are compiled
  modules of their own), and asking it for anything else loads it whole.
- pycolmap (0.3 to 0.4 s) takes SIGTERM over as it loads (its logging library prints a stack trace and kills the
  process), which the command's own handler must win over. :func:`keep_sigterm_handler_over_colmap` puts the
  handler back each time pycolmap loads, so that commands that never reconstruct or read COLMAP files (``info``,
  ``plan``, ``tag``, ``check``, ``detect`` with a cameras JSON) need not load it at all. The jobs import it from
  the main thread (their modules' imports, or reading the cameras before a job starts), the only thread that
  may set a signal handler.
"""

import importlib.abc
import importlib.machinery
import importlib.util
import signal
import sys
import threading
import types

#: Open3D's Plotly viewer, and the functions ``open3d.visualization`` imports from it as it loads.
PLOTTING_MODULE = "open3d.visualization.draw_plotly"
PLOTTING_FUNCTIONS = ("get_plotly_fig", "draw_plotly", "draw_plotly_server")
#: SciPy's linear algebra package, which numba imports for its compiled BLAS module alone.
LINEAR_ALGEBRA_PACKAGE = "scipy.linalg"


class _DeferredModule(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """Finds the module ``name`` and gives a module that runs the real one's code on first use.

    ``functions`` are the names other modules import from it as they load: they get functions that load the
    real module when called. A package keeps its folder, so that its submodules still load on their own.
    """

    def __init__(self, name: str, functions: tuple[str, ...] = ()) -> None:
        self.name = name
        self.functions = functions

    def find_spec(self, fullname, path, target=None):
        if fullname != self.name:
            return None
        real = importlib.machinery.PathFinder.find_spec(fullname, path)
        if real is None:
            return None
        spec = importlib.util.spec_from_loader(fullname, self, origin=real.origin,
                                               is_package=real.submodule_search_locations is not None)
        spec.submodule_search_locations = real.submodule_search_locations
        spec.loader_state = real
        return spec

    def create_module(self, spec):
        return None

    def exec_module(self, module: types.ModuleType) -> None:
        real_spec = module.__spec__.loader_state
        # The engine's threads may be first to ask; the real code must run once.
        loading = threading.Lock()

        def load() -> types.ModuleType:
            """Run the real module's code in ``module``, once; it then is the real module."""
            with loading:
                if "__getattr__" in module.__dict__:
                    del module.__getattr__
                    real_spec.loader.exec_module(module)
            return module

        def deferred_function(name: str):
            def call(*args, **kwargs):
                return getattr(load(), name)(*args, **kwargs)

            call.__name__ = call.__qualname__ = name
            return call

        def attribute(name: str):
            if name.startswith("__") and name.endswith("__") and name != "__all__":
                # The import system asks for __path__ and the like, which the real module need not answer;
                # ``__all__`` is the real module's, for ``from module import *``.
                raise AttributeError(name)
            if name in self.functions:
                return deferred_function(name)
            return getattr(load(), name)

        module.__file__ = real_spec.origin
        module.__getattr__ = attribute


def _defer(name: str, functions: tuple[str, ...] = ()) -> None:
    """Put a :class:`_DeferredModule` for ``name`` in place, unless the module is loaded or the deferral is in
    place already."""
    if name in sys.modules or any(isinstance(finder, _DeferredModule) and finder.name == name
                                  for finder in sys.meta_path):
        return
    sys.meta_path.insert(0, _DeferredModule(name, functions))


def defer_open3d_plotting() -> None:
    """Load Open3D's Plotly viewer on first use rather than with ``import open3d`` (see the module docstring).

    Does nothing once Open3D is loaded, or when the deferral is in place already.
    """
    if "open3d" in sys.modules:
        return
    _defer(PLOTTING_MODULE, PLOTTING_FUNCTIONS)


def defer_scipy_linalg() -> None:
    """Run ``scipy.linalg``'s own code on first use rather than when numba looks for a BLAS (see the module
    docstring).

    Does nothing once ``scipy.linalg`` is loaded, or when the deferral is in place already.
    """
    _defer(LINEAR_ALGEBRA_PACKAGE)


class _SigtermAfterColmap(importlib.abc.MetaPathFinder):
    """Finds pycolmap as the other finders do, with a loader that puts the SIGTERM handler back after it."""

    def find_spec(self, fullname, path, target=None):
        if fullname != "pycolmap":
            return None
        spec = importlib.machinery.PathFinder.find_spec(fullname, path)
        if spec is not None and spec.loader is not None:
            spec.loader = _HandlerKeepingLoader(spec.loader)
        return spec


class _HandlerKeepingLoader(importlib.abc.Loader):
    """``loader``, putting back the SIGTERM disposition set from Python before the module ran: a handler, or
    ``SIG_IGN`` and ``SIG_DFL`` (a process that ignores SIGTERM keeps ignoring it, one that dies of it dies
    without a stack trace)."""

    def __init__(self, loader: importlib.abc.Loader) -> None:
        self._loader = loader

    def __getattr__(self, name: str):
        return getattr(self._loader, name)

    def create_module(self, spec):
        return self._loader.create_module(spec)

    def exec_module(self, module: types.ModuleType) -> None:
        handler = signal.getsignal(signal.SIGTERM)
        self._loader.exec_module(module)
        # None: the disposition was set outside Python, and Python cannot put it back.
        if handler is not None and threading.current_thread() is threading.main_thread():
            signal.signal(signal.SIGTERM, handler)


def keep_sigterm_handler_over_colmap() -> None:
    """Whenever pycolmap loads from now on, the SIGTERM handler set from Python before it stays (see the module
    docstring). Does nothing when pycolmap is loaded already or the finder is in place."""
    if "pycolmap" in sys.modules or any(isinstance(finder, _SigtermAfterColmap) for finder in sys.meta_path):
        return
    sys.meta_path.insert(0, _SigtermAfterColmap())

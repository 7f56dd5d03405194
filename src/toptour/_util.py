"""Small helpers shared across modules."""

from __future__ import annotations

import importlib.util
import math
import sys


def plain(x):
    """``x`` as plain JSON-able python: numpy scalars/arrays to python, inf/nan to None."""
    if isinstance(x, dict):
        return {str(k): plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [plain(v) for v in x]
    if hasattr(x, "tolist"):
        return plain(x.tolist())
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    return x


def read_text(path, kind: str, what: str = "read") -> str:
    """The text of a user's file, or a :class:`~toptour.errors.ProblemError` naming it: not
    found, a directory, not UTF-8 (a byte-order mark is allowed), or holding NUL bytes.
    ``kind`` says what the file should be (``"a problem file is TOML text"``)."""
    from pathlib import Path

    from .errors import ProblemError

    path = Path(path)
    if path.is_dir():
        raise ProblemError(f"{path}: is a directory, not a file ({kind})")
    try:
        text = path.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise ProblemError(f"{path}: no such file") from None
    except UnicodeDecodeError as exc:
        raise ProblemError(f"{path}: not UTF-8 text (byte {exc.start}): {kind}") from None
    except OSError as exc:
        raise ProblemError(f"{path}: cannot {what}: {exc.strerror}") from None
    if "\x00" in text:
        raise ProblemError(f"{path}: holds NUL bytes: {kind}")
    return text


try:  # compiled loops (numba, on-disk cache); without numba they run as plain Python
    from numba import njit

    HAVE_NUMBA = True
except ImportError:  # pragma: no cover - exercised only without numba
    HAVE_NUMBA = False

    def njit(*args, **kwargs):
        """Stands for numba's ``njit`` without numba: the function itself, uncompiled."""
        if args and callable(args[0]):
            return args[0]
        return lambda f: f


def lazy_module(name: str):
    """The module ``name``, its body run on first attribute access (importlib's LazyLoader).

    For heavy imports that most runs never touch (``scipy.sparse``: ~140 ms at every worker
    start, needed only by the Clarabel, CVXPY, RBF, sequential and shape code paths)."""
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.find_spec(name)
    if spec is None:
        raise ImportError(f"no module named {name!r}")
    loader = importlib.util.LazyLoader(spec.loader)
    spec.loader = loader
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    loader.exec_module(module)
    return module

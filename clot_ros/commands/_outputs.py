"""Output paths of the offline commands: checked before any computing, written safely.

Every ``--plot``, ``--output`` and ``-o`` is checked when the command starts (the directory
exists and is writable, the format is known from the extension, an existing file or a
non-empty report directory is refused unless ``--force``), so that a typo costs nothing. A
file is written to a temporary name next to it and renamed into place, so that a failed write
leaves an existing file as it was. When a write fails anyway (disk full, directory removed
while computing) the command still prints its results, then exits with one error line.
"""

from collections.abc import Callable
import os
from pathlib import Path
import tempfile

from clot_ros.cli import UserError

YAML_SUFFIXES = ('yaml', 'yml')


def plot_formats() -> list[str]:
    """Return the file extensions matplotlib can write (Agg backend, as the commands use)."""
    from matplotlib.backend_bases import FigureCanvasBase

    return sorted(FigureCanvasBase.get_supported_filetypes())


def _writable_directory(option: str, text: str, directory: Path) -> None:
    if not directory.is_dir():
        what = 'is not a directory' if directory.exists() else 'does not exist'
        raise UserError(f'{option} {text}: directory {directory} {what}')
    if not os.access(directory, os.W_OK | os.X_OK):
        raise UserError(f'{option} {text}: directory {directory} is not writable')


def check_output_file(option: str, text: str, force: bool,
                      formats: list[str] | tuple[str, ...] | None = None) -> Path:
    """Check an output file before computing; returns it as a Path (UserError if unusable)."""
    if not text:
        raise UserError(f"{option} '': empty path")
    path = Path(text)
    if formats is not None:
        suffix = path.suffix[1:].lower()
        if suffix not in formats:
            what = f'format {suffix!r} is not supported' if suffix else 'no file extension'
            raise UserError(f'{option} {text}: {what} (use one of {", ".join(formats)})')
    if path.is_dir():
        raise UserError(f'{option} {text}: is a directory')
    if (path.exists() or path.is_symlink()) and not force:
        raise UserError(f'{option} {text}: file exists (--force replaces it)')
    _writable_directory(option, text, path.parent)
    return path


def check_output_directory(option: str, text: str, force: bool) -> Path:
    """Check an output directory (created later if missing); refuse a non-empty one."""
    if not text:
        raise UserError(f"{option} '': empty path (use {option} . for the current directory)")
    path = Path(text)
    if path.exists():
        if not path.is_dir():
            raise UserError(f'{option} {text}: not a directory')
        if not force and any(path.iterdir()):
            raise UserError(f'{option} {text}: directory is not empty (--force writes into it, '
                            'replacing the files of an earlier report)')
        _writable_directory(option, text, path)
        return path
    ancestor = path.absolute().parent
    while not ancestor.exists():
        ancestor = ancestor.parent
    _writable_directory(option, text, ancestor)
    return path


def _new_file_mode() -> int:
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


def write_atomically(path: Path, write: Callable[[Path], object], force: bool) -> None:
    """Call ``write(temporary)`` next to ``path``, then rename it to ``path`` (OSError on failure).

    Without ``force`` a file that appeared at ``path`` meanwhile is not replaced
    (FileExistsError). On failure ``path`` is unchanged and no temporary file is left.
    """
    fd, name = tempfile.mkstemp(prefix=f'.{path.name}.', suffix='.tmp', dir=path.parent)
    os.close(fd)
    temporary = Path(name)
    try:
        mode = path.stat().st_mode & 0o7777 if path.exists() else _new_file_mode()
        write(temporary)
        os.chmod(temporary, mode)
        if not force and path.exists():
            raise FileExistsError(17, 'File exists (created while computing)', str(path))
        os.replace(temporary, path)
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise


def write_text_atomically(path: Path, text: str, force: bool) -> None:
    write_atomically(path, lambda temporary: temporary.write_text(text), force)


def fallback_file(prefix: str, suffix: str, text: str) -> Path | None:
    """Save ``text`` to a new file in the temporary directory; None if that fails too."""
    try:
        fd, name = tempfile.mkstemp(prefix=prefix, suffix=suffix)
        with os.fdopen(fd, 'w') as stream:
            stream.write(text)
    except OSError:
        return None
    return Path(name)


def write_error(path: Path | str, exc: OSError) -> str:
    """Format ``cannot write PATH: reason`` (one line)."""
    return f'cannot write {path}: {exc.strerror or exc}'

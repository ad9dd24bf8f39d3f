"""Download the data files listed in ``configs/fetch/*.yaml`` into ``data/raw/``.

Command line (run from the repository root)::

    python -m cpidlm.data.fetch                          # dataset=ngsim_i80 dest=data/raw
    python -m cpidlm.data.fetch dataset=ngsim_us101 dest=/big/disk/raw
    python -m cpidlm.data.fetch dataset=ngsim_i80_platoons      # a curated data set
    python -m cpidlm.data.fetch dataset=openacc_astazero mirror=/copy/of/data   # from a copy

The curated data sets (the folders the data configs read under ``paths.data_root``) list
their files in a checksum file beside their config (``configs/fetch/checksums/<name>.sha256``,
the ``sha256sum`` format, paths relative to the data set's folder) and are downloaded from
``base_url`` + the file's path. ``mirror=<url or folder>`` replaces every source by
``<mirror>/<data set folder>/<path>``: a copy of the data root elsewhere (a ``file://``
address, a plain folder or an ``http(s)://`` address).

Every file of a dataset spec is

1. skipped when it is already in place and verified (size and sha256 when the config pins
   them; present files without a pinned checksum are trusted and say so);
2. otherwise streamed to ``<name>.part`` in chunks (resumed with an HTTP ``Range`` request
   when a partial file is left from an interrupted run), checked against the expected size
   and sha256, and only then renamed atomically to ``<name>``;
3. unpacked next to itself when it is an archive (``.zip``, ``.tar``, ``.tar.gz``/``.tgz``,
   ``.tar.bz2``, ``.tar.xz``); a marker file ``.<name>.unpacked.json`` records what was
   unpacked so a second run does not unpack again.

When a file has no ``sha256`` in its config, the checksum of the download is printed with
the override that pins it. Every failure is a :class:`~cpidlm.data.errors.DataError` with
one line that says what to do (usually: download the file by hand from the publisher's
landing page into the folder named in the message, then rerun to verify and unpack).

Dataset spec (one mapping per dataset, see ``configs/fetch/ngsim_i80.yaml``)::

    name: ngsim_i80
    landing_page: https://...        # where a person downloads the files by hand
    subdir: ngsim_i80                # folder under dest for this dataset's files
    files:
      - url: https://...
        filename: trajectories.csv   # optional: default from the URL
        subdir: ngsim                # optional: overrides the dataset's subdir
        size: null                   # bytes, or null when unknown
        sha256: null                 # hex digest, or null when unknown
        unpack: null                 # null = unpack if the name is an archive; true/false
        unpack_nested: false         # also unpack archives found inside the archive
    expect_in_archives: [a.csv]      # optional: names the readers need; a warning lists
                                     # those no unpacked archive holds
    base_url: https://...            # optional, with checksums: the files' common address
    checksums: checksums/x.sha256    # optional: "<sha256>  <relative path>" lines (beside
                                     # configs/fetch/), each a file at base_url/<path>
"""

from __future__ import annotations

import hashlib
import http.client
import json
import os
import re
import sys
import tarfile
import urllib.error
import urllib.parse
import urllib.request
import zipfile
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import hydra
from omegaconf import DictConfig, OmegaConf

from cpidlm.data.errors import DataError
from cpidlm.entrypoints import CONFIG_DIR

#: Folder of the repository's Hydra configs (``configs/`` beside the package).

CHUNK_SIZE = 1 << 20
USER_AGENT = "cpidlm-fetch/0.1 (+https://github.com/; research data download)"

_ZIP_SUFFIXES = (".zip",)
_TAR_SUFFIXES = (".tar", ".tar.gz", ".tgz", ".tar.bz2", ".tbz2", ".tar.xz", ".txz")
_UNSUPPORTED_ARCHIVES = {
    ".7z": "7z x {file} -o{dir}",
    ".rar": "unrar x {file} {dir}/",
    ".gz": "gunzip -k {file}",
    ".bz2": "bunzip2 -k {file}",
    ".xz": "unxz -k {file}",
    ".zst": "unzstd {file}",
}

Log = Callable[[str], None]

#: Data sets with more files than this show one progress bar over files instead of a line
#: per file.
MANY_FILES = 10


def _print(message: str) -> None:
    print(message, flush=True)


# --------------------------------------------------------------------------------------
# spec handling


def _to_dict(spec: Any) -> dict:
    """Return a plain ``dict`` for a mapping or an OmegaConf node."""
    if isinstance(spec, DictConfig):
        return OmegaConf.to_container(spec, resolve=True)  # type: ignore[return-value]
    if not isinstance(spec, Mapping):
        raise DataError("fetch config", f"a dataset spec must be a mapping, got {type(spec)}")
    return dict(spec)


def filename_from_url(url: str) -> str:
    """Local file name for ``url``: its ``filename=`` query value, else its last path part."""
    parsed = urllib.parse.urlparse(url)
    query = urllib.parse.parse_qs(parsed.query)
    if query.get("filename"):
        return Path(query["filename"][0]).name
    name = Path(urllib.parse.unquote(parsed.path)).name
    if not name:
        raise DataError(url, "cannot derive a file name from the URL; set `filename:` in config")
    return name


def _archive_kind(path: Path) -> str | None:
    """``"zip"``, ``"tar"``, ``"unsupported"`` or ``None`` (not an archive) by file name."""
    name = path.name.lower()
    if name.endswith(_ZIP_SUFFIXES):
        return "zip"
    if name.endswith(_TAR_SUFFIXES):
        return "tar"
    if any(name.endswith(s) for s in _UNSUPPORTED_ARCHIVES):
        return "unsupported"
    return None


def _landing(spec: dict) -> str:
    return spec.get("landing_page") or "the publisher's download page"


def _size_text(n: int | None) -> str:
    if n is None:
        return "size unknown"
    value = float(n)
    for unit in ("B", "kB", "MB"):
        if value < 1000:
            return f"{value:.0f} {unit}" if unit == "B" else f"{value:.1f} {unit}"
        value /= 1000
    return f"{value:.2f} GB"


def sha256_of(path: Path, chunk_size: int = CHUNK_SIZE) -> str:
    """Hex sha256 digest of the file at ``path``."""
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        while chunk := fh.read(chunk_size):
            digest.update(chunk)
    return digest.hexdigest()


# --------------------------------------------------------------------------------------
# download


def _check_expected(path: Path, entry: dict, got_sha: str | None) -> str | None:
    """Problem text when ``path`` does not match the entry's size/sha256, else ``None``."""
    size = entry.get("size")
    if size is not None and path.stat().st_size != int(size):
        return f"size is {path.stat().st_size} bytes, expected {int(size)}"
    expected = entry.get("sha256")
    if expected:
        got = got_sha or sha256_of(path)
        if got.lower() != str(expected).lower():
            return f"sha256 is {got}, expected {expected}"
    return None


def _open(url: str, start: int, timeout: float):
    headers = {"User-Agent": USER_AGENT}
    if start:
        headers["Range"] = f"bytes={start}-"
    return urllib.request.urlopen(urllib.request.Request(url, headers=headers), timeout=timeout)


def _download(
    url: str,
    target: Path,
    entry: dict,
    spec: dict,
    *,
    timeout: float,
    chunk_size: int,
    progress: bool,
    log: Log,
) -> str:
    """Stream ``url`` to ``target`` via ``target.part``; return the sha256 of the result.

    A ``.part`` file left by an interrupted run is resumed with a ``Range`` request (and
    restarted if the server ignores the range). Raises :class:`DataError` on HTTP and
    network errors (the ``.part`` file is kept for resuming) and on size or checksum
    mismatch (the ``.part`` file is deleted).
    """
    folder = target.parent
    part = target.with_name(target.name + ".part")
    hand = f"download it by hand from {_landing(spec)} into {folder} as {target.name}"
    expected_size = entry.get("size")
    start = part.stat().st_size if part.exists() else 0
    if expected_size is not None and start > int(expected_size):
        part.unlink()
        start = 0

    if start and expected_size is not None and start == int(expected_size):
        log(f"{part.name} is complete from an earlier run; checking it")
        return _finish(part, target, entry, spec, sha256_of(part, chunk_size))

    response = _connect(url, start, timeout, hand)
    if response is None:  # 416 range not satisfiable: the partial file is stale
        part.unlink()
        start = 0
        response = _connect(url, 0, timeout, hand)
    assert response is not None

    digest = hashlib.sha256()
    with response:
        status = getattr(response, "status", 200)
        if start and status == 206:
            match = re.match(r"bytes (\d+)-", response.headers.get("Content-Range", ""))
            if not match or int(match.group(1)) != start:
                raise DataError(
                    url,
                    "server answered the resume request with a wrong range; "
                    f"delete {part} and rerun",
                )
            with open(part, "rb") as fh:
                while chunk := fh.read(chunk_size):
                    digest.update(chunk)
            mode = "ab"
            log(f"resuming {target.name} at byte {start}")
        else:
            start = 0
            mode = "wb"
        length = response.headers.get("Content-Length")
        total = start + int(length) if length is not None else None
        if total is None and expected_size is not None:
            total = int(expected_size)
        received = start
        bar = _progress_bar(total, start, target.name, progress)
        folder.mkdir(parents=True, exist_ok=True)
        try:
            with open(part, mode) as out:
                while True:
                    try:
                        chunk = response.read(chunk_size)
                    except (OSError, http.client.HTTPException) as err:
                        raise DataError(
                            url,
                            f"download interrupted after {received} bytes ({err}); rerun the "
                            f"command to resume, or {hand}",
                        ) from None
                    if not chunk:
                        break
                    out.write(chunk)
                    digest.update(chunk)
                    received += len(chunk)
                    if bar is not None:
                        bar.update(len(chunk))
        finally:
            if bar is not None:
                bar.close()

    if length is not None and received != start + int(length):
        raise DataError(
            url,
            f"download ended after {received} of {start + int(length)} bytes; rerun the "
            f"command to resume, or {hand}",
        )
    return _finish(part, target, entry, spec, digest.hexdigest())


def _connect(url: str, start: int, timeout: float, hand: str):
    """Open ``url`` (from byte ``start``); ``None`` if the server rejects the range (416).

    HTTP and network errors become a :class:`DataError` that says how to get the file by
    hand (``hand``).
    """
    try:
        return _open(url, start, timeout)
    except urllib.error.HTTPError as err:
        if err.code == 416 and start:
            return None
        raise DataError(url, f"HTTP {err.code} {err.reason}; {hand}") from None
    except (urllib.error.URLError, TimeoutError, ConnectionError) as err:
        reason = getattr(err, "reason", err)
        raise DataError(
            url,
            f"cannot connect ({reason}): this machine looks offline or the host is "
            f"unreachable; {hand}, then rerun this command to verify and unpack it",
        ) from None


def _finish(part: Path, target: Path, entry: dict, spec: dict, got_sha: str) -> str:
    """Check ``part`` against the entry's size/sha256 and rename it to ``target``.

    A file that does not match is deleted and raises :class:`DataError`.
    """
    problem = _check_expected(part, entry, got_sha)
    if problem:
        part.unlink()
        raise DataError(
            target,
            f"downloaded file {problem}; deleted it. The file on the server changed or the "
            f"config is wrong: check {_landing(spec)} and fix size/sha256 in the config",
        )
    os.replace(part, target)
    return got_sha


def _progress_bar(total: int | None, initial: int, name: str, enabled: bool, unit: str = "B"):
    if not enabled:
        return None
    try:
        from tqdm import tqdm
    except ImportError:  # pragma: no cover - tqdm is a dependency
        return None
    return tqdm(
        total=total,
        initial=initial,
        unit=unit,
        unit_scale=unit == "B",
        unit_divisor=1024,
        desc=name,
        disable=None,
        leave=False,
    )


# --------------------------------------------------------------------------------------
# unpack


def _safe_members_zip(archive: zipfile.ZipFile, root: Path, where: Path) -> list[str]:
    names = []
    root_resolved = root.resolve()
    for info in archive.infolist():
        dest = (root / info.filename).resolve()
        if not dest.is_relative_to(root_resolved):
            raise DataError(
                where,
                f"archive member {info.filename!r} would be written outside "
                f"{root}; refusing to unpack it",
            )
        names.append(info.filename)
    return names


def _unpack_one(archive_path: Path, into: Path) -> list[Path]:
    """Unpack ``archive_path`` into ``into``; return the regular files written."""
    kind = _archive_kind(archive_path)
    if kind not in ("zip", "tar"):
        # by content, for names without a known extension
        if zipfile.is_zipfile(archive_path):
            kind = "zip"
        elif tarfile.is_tarfile(archive_path):
            kind = "tar"
    if kind == "zip":
        try:
            with zipfile.ZipFile(archive_path) as zf:
                names = _safe_members_zip(zf, into, archive_path)
                zf.extractall(into)
        except zipfile.BadZipFile as err:
            raise DataError(
                archive_path,
                f"not a valid zip file ({err}); delete it and rerun "
                "the command to download it again",
            ) from None
        return [into / n for n in names if not n.endswith("/")]
    if kind == "tar":
        try:
            with tarfile.open(archive_path) as tf:
                members = tf.getmembers()
                if hasattr(tarfile, "data_filter"):
                    tf.extractall(into, filter="data")
                else:  # pragma: no cover - Python < 3.10.12 / 3.11.4
                    root = into.resolve()
                    for m in members:
                        if not (root / m.name).resolve().is_relative_to(root) or m.issym():
                            raise DataError(archive_path, f"unsafe archive member {m.name!r}")
                    tf.extractall(into)
        except tarfile.TarError as err:
            raise DataError(
                archive_path,
                f"not a valid tar archive ({err}); delete it and "
                "rerun the command to download it again",
            ) from None
        return [into / m.name for m in members if m.isfile()]
    suffix = next(
        (s for s in _UNSUPPORTED_ARCHIVES if archive_path.name.lower().endswith(s)),
        archive_path.suffix or "(no extension)",
    )
    how = _UNSUPPORTED_ARCHIVES.get(suffix, "your archive tool").format(file=archive_path, dir=into)
    raise DataError(
        archive_path,
        f"cannot unpack archive type {suffix} (supported: .zip, .tar, .tar.gz/.tgz, .tar.bz2, "
        f".tar.xz); unpack it by hand into {into} (e.g. `{how}`) and set `unpack: false` for "
        f"this file in the config",
    )


def _unpack(archive_path: Path, nested: bool, log: Log) -> list[Path]:
    """Unpack ``archive_path`` next to itself (and, if ``nested``, archives inside it)."""
    into = archive_path.parent
    files = _unpack_one(archive_path, into)
    log(f"unpacked {archive_path.name}: {len(files)} files into {into}")
    if nested:
        for inner in [f for f in files if _archive_kind(f) in ("zip", "tar")]:
            inner_files = _unpack_one(inner, inner.parent)
            log(f"unpacked {inner.relative_to(into)}: {len(inner_files)} files")
            files.extend(inner_files)
    return files


def _marker(target: Path) -> Path:
    return target.with_name(f".{target.name}.unpacked.json")


def _already_unpacked(target: Path) -> list[Path] | None:
    """Files recorded by a previous unpack of ``target`` if they are all still there."""
    marker = _marker(target)
    if not marker.exists():
        return None
    try:
        record = json.loads(marker.read_text())
    except (OSError, json.JSONDecodeError):
        return None
    if record.get("size") != target.stat().st_size:
        return None
    files = [target.parent / f for f in record.get("files", [])]
    return files if all(f.exists() for f in files) else None


# --------------------------------------------------------------------------------------
# checksum lists and mirrors


def read_checksums(path: Path) -> list[tuple[str, str]]:
    """``(sha256, relative path)`` pairs of a ``sha256sum``-format file (``#`` comments)."""
    if not path.is_file():
        raise DataError(
            path,
            "checksum file not found; the fetch config names a file that is "
            "not in configs/fetch/checksums/",
        )
    pairs = []
    for number, line in enumerate(path.read_text().splitlines(), start=1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        digest, _, rel = line.partition(" ")
        rel = rel.strip().lstrip("*")
        if not re.fullmatch(r"[0-9a-fA-F]{64}", digest) or not rel:
            raise DataError(path, f"line {number} is not '<sha256>  <path>': {line!r}")
        pairs.append((digest.lower(), rel))
    return pairs


def mirror_base(mirror: str) -> str:
    """A mirror given as a folder (``/data``, ``~/data``) becomes a ``file://`` address."""
    if re.match(r"^[a-zA-Z][a-zA-Z0-9+.-]*://", mirror):
        return mirror.rstrip("/")
    return Path(mirror).expanduser().absolute().as_uri()


def _join(base: str, rel: str) -> str:
    return base.rstrip("/") + "/" + urllib.parse.quote(rel)


def expand_files(spec: dict, mirror: str | None = None) -> list[dict]:
    """The spec's ``files`` plus one entry per line of its ``checksums`` file.

    With ``mirror`` every file is taken from ``<mirror>/<spec subdir>/<path>`` instead of its
    own ``url`` (a listed file's path is its ``subdir``/``filename`` under the spec's folder).
    """
    subdir = spec.get("subdir") or spec.get("name", "dataset")
    files = [dict(f) for f in spec.get("files") or []]
    if spec.get("checksums"):
        listing = Path(str(spec["checksums"]))
        if not listing.is_absolute():
            listing = CONFIG_DIR / "fetch" / listing
        base = spec.get("base_url")
        if not base and not mirror:
            raise DataError(f"fetch config {spec.get('name')}", "`checksums` needs `base_url`")
        for digest, rel in read_checksums(listing):
            parent = Path(rel).parent.as_posix()
            files.append(
                {
                    "url": _join(base, rel) if base else None,
                    "filename": Path(rel).name,
                    "subdir": subdir if parent == "." else f"{subdir}/{parent}",
                    "sha256": digest,
                    "unpack": False,
                }
            )
    for entry in files:  # every entry names its file and folder under dest
        if entry.get("url") and not entry.get("filename"):
            entry["filename"] = filename_from_url(entry["url"])
        entry["subdir"] = entry.get("subdir") or subdir
    if mirror:
        root = mirror_base(mirror)
        for entry in files:
            entry["url"] = _join(root, f"{entry['subdir']}/{entry['filename']}")
    return files


# --------------------------------------------------------------------------------------
# public API


def fetch_dataset(
    spec: Mapping[str, Any],
    dest: Path | str,
    *,
    force: bool = False,
    timeout: float = 60.0,
    chunk_size: int = CHUNK_SIZE,
    progress: bool = True,
    log: Log = _print,
    mirror: str | None = None,
) -> list[Path]:
    """Download, verify and unpack every file of one dataset spec.

    Args:
        spec: a dataset spec (``configs/fetch/<name>.yaml``; see the module docstring).
        dest: root folder; files go to ``dest / (file subdir or spec subdir or spec name)``.
        force: download again even when a verified file is present.
        timeout: seconds without data before a connection counts as failed.
        chunk_size: bytes per read.
        progress: show a tqdm progress bar (only on a terminal).
        log: receives one line per action (default: print); a data set of more than
            :data:`MANY_FILES` files logs a summary and shows one bar over its files.
        mirror: take every file from ``<mirror>/<folder>/<name>`` (see :func:`expand_files`).

    Returns:
        The files ready for use: each downloaded file that is not an archive, and the
        files unpacked from each archive.

    Raises:
        DataError: on HTTP or network errors, size or checksum mismatch, or an archive
        type that cannot be unpacked; the message says what to do.
    """
    spec = _to_dict(spec)
    name = spec.get("name", "dataset")
    files = expand_files(spec, mirror)
    if not files:
        raise DataError(
            f"fetch config {name}",
            "no `files:` to download; list them in the "
            "dataset's config (configs/fetch/<name>.yaml)",
        )
    dest = Path(dest).expanduser().absolute()
    ready: list[Path] = []
    archive_files: list[Path] = []
    many = len(files) > MANY_FILES
    counts = {"downloaded": 0, "present": 0}
    file_bar = None
    if many:
        log(f"{name}: {len(files)} files into {dest / (spec.get('subdir') or name)}")
        file_bar = _progress_bar(len(files), 0, name, progress, unit="file")
        file_log, progress_each = (lambda _: None), False
    else:
        file_log, progress_each = log, progress
    try:
        for i, entry in enumerate(files):
            fresh = _fetch_one(
                i,
                dict(entry),
                spec,
                dest,
                ready,
                archive_files,
                force=force,
                timeout=timeout,
                chunk_size=chunk_size,
                progress=progress_each,
                log=file_log,
            )
            counts["downloaded" if fresh else "present"] += 1
            if file_bar is not None:
                file_bar.update(1)
    finally:
        if file_bar is not None:
            file_bar.close()
    if many:
        log(
            f"{name}: {counts['downloaded']} downloaded, {counts['present']} already present; "
            f"all {len(files)} sha256 verified"
            if all(f.get("sha256") for f in files)
            else f"{name}: {counts['downloaded']} downloaded, {counts['present']} present"
        )
    _warn_missing(spec, archive_files, log)
    return ready


def _fetch_one(
    i: int,
    entry: dict,
    spec: dict,
    dest: Path,
    ready: list[Path],
    archive_files: list[Path],
    *,
    force: bool,
    timeout: float,
    chunk_size: int,
    progress: bool,
    log: Log,
) -> bool:
    """Fetch file ``i`` of ``spec`` (see :func:`fetch_dataset`); append what is ready for use
    to ``ready`` (and unpacked files to ``archive_files``); ``True`` if it was downloaded."""
    name = spec.get("name", "dataset")
    entry = dict(entry)
    url = entry.get("url")
    if not url:
        raise DataError(
            f"fetch config {name}, file {i}",
            f"no `url:`; download the file by hand from {_landing(spec)} "
            f"or set the URL in the config",
        )
    filename = entry.get("filename") or filename_from_url(url)
    folder = dest / (entry.get("subdir") or spec.get("subdir") or name)
    target = folder / filename
    unpack = entry.get("unpack")
    kind = _archive_kind(target)
    if unpack is None:
        unpack = kind is not None

    got_sha: str | None = None
    if target.exists() and not force:
        problem = _check_expected(target, entry, None)
        if problem is None:
            verified = (
                "verified"
                if entry.get("sha256")
                else (
                    "size verified, no sha256 in config"
                    if entry.get("size") is not None
                    else "not verified: no size or sha256 in config"
                )
            )
            log(f"{target}: already present ({verified}); skipping download")
        else:
            log(f"{target}: present but {problem}; downloading it again")
            target.unlink()
    if not target.exists() or force:
        folder.mkdir(parents=True, exist_ok=True)
        if force:
            target.with_name(target.name + ".part").unlink(missing_ok=True)
        expected = entry.get("size")
        log(f"downloading {url}\n  -> {target} ({_size_text(expected)})")
        got_sha = _download(
            url,
            target,
            entry,
            spec,
            timeout=timeout,
            chunk_size=chunk_size,
            progress=progress,
            log=log,
        )
        if entry.get("sha256"):
            log(f"{target.name}: {target.stat().st_size} bytes, sha256 verified")
        else:
            log(
                f"{target.name}: {target.stat().st_size} bytes, sha256 {got_sha} (not "
                f"checked: the config has no checksum). To pin it, set `size: "
                f"{target.stat().st_size}` and `sha256: {got_sha}` for this file in "
                f"configs/fetch/{name}.yaml, or pass "
                f"datasets.{name}.files.{i}.sha256={got_sha}"
            )

    if not unpack:
        ready.append(target)
        return got_sha is not None
    files = _unpack_entry(target, entry, got_sha, force=force, log=log)
    ready.extend(files)
    archive_files.extend(files)
    return got_sha is not None


def _unpack_entry(
    target: Path, entry: dict, got_sha: str | None, *, force: bool, log: Log
) -> list[Path]:
    """Unpack the archive ``target`` (unless an earlier run did and its files are all
    there: then return those) and record what it unpacked beside it."""
    previous = None if (force or got_sha) else _already_unpacked(target)
    if previous is not None:
        log(f"{target.name}: already unpacked ({len(previous)} files); skipping")
        return previous
    unpacked = _unpack(target, bool(entry.get("unpack_nested", False)), log)
    _marker(target).write_text(
        json.dumps(
            {
                "archive": target.name,
                "size": target.stat().st_size,
                "sha256": got_sha or entry.get("sha256"),
                "files": [str(f.relative_to(target.parent)) for f in unpacked],
            },
            indent=1,
        )
    )
    return unpacked


def _warn_missing(spec: dict, unpacked: list[Path], log: Log) -> None:
    """Log the ``expect_in_archives`` names that no unpacked file carries."""
    expect = spec.get("expect_in_archives") or []
    names = {p.name for p in unpacked}
    missing = [e for e in expect if Path(e).name not in names]
    if unpacked and missing:
        log(
            f"warning: the unpacked archives lack {', '.join(missing)}; the readers "
            f"look for these names, so check the layout (or place the files by hand)"
        )


def run(cfg: Any) -> list[Path]:
    """Fetch ``cfg.datasets[cfg.dataset]`` into ``cfg.dest`` (the composed ``fetch`` config);
    ``dataset=curated`` fetches every data set of ``cfg.curated`` in turn."""
    datasets = cfg.get("datasets") or {}
    name = cfg.get("dataset")
    names = list(cfg.get("curated") or []) if name == "curated" else [name]
    for each in names:
        if each not in datasets:
            raise DataError(
                "fetch config",
                f"unknown dataset {each!r}; choose one of "
                f"{', '.join(sorted(datasets))} or curated (dataset=<name>)",
            )
    dest = Path(str(cfg.get("dest", "data/raw"))).expanduser()
    files: list[Path] = []
    for each in names:
        spec = _to_dict(datasets[each])
        spec.setdefault("name", each)
        got = fetch_dataset(
            spec,
            dest,
            force=bool(cfg.get("force", False)),
            timeout=float(cfg.get("timeout", 60.0)),
            progress=bool(cfg.get("progress", True)),
            mirror=cfg.get("mirror") or None,
        )
        print(f"{each}: {len(got)} files ready under {dest.resolve()}", flush=True)
        files.extend(got)
    return files


@hydra.main(version_base="1.3", config_path=str(CONFIG_DIR), config_name="fetch")
def main(cfg: DictConfig) -> None:
    """Command line entry point: ``python -m cpidlm.data.fetch dataset=<name> dest=<dir>``.

    Prints a :class:`DataError` as one line on stderr and exits with status 2.
    """
    try:
        run(cfg)
    except DataError as err:
        print(f"error: {err}", file=sys.stderr, flush=True)
        sys.exit(2)


if __name__ == "__main__":
    main()

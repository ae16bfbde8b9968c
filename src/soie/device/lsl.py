"""Lab Streaming Layer (LSL): the EMG inlet, liblsl's configuration and availability.

Labs synchronise EMG amplifiers, markers and devices with LSL; LabRecorder records every
stream into one XDF file on one clock (:mod:`soie.data.xdf` reads it). This module is built on
``pylsl`` (the ``lsl`` extra, ``pip install 'soie[lsl]'``), whose wheel ships liblsl; pylsl is
imported on first use, so the module loads without it. :func:`liblsl_problem` says whether
liblsl loads here.

EMG in
    :class:`EmgInlet` resolves the stream of a given name (type ``EMG``), reads the flexor
    and extensor channels (labels or indices, :mod:`soie.data.streams`) in mV with their LSL
    timestamps (s, the local LSL clock: clock-synchronised and monotone). It opens the inlet
    with ``recover=False``: a lost outlet (amplifier app closed, computer gone) raises
    :class:`StreamLost` at once rather than being silently reconnected, and the inlet never
    returns samples it did not receive (no zeros, no repeats). Samples still queued in the
    inlet when the loss is noticed are dropped by liblsl.
Events and state out
    :mod:`soie.device.lsl_outlets`: the session's markers, the controller state and a
    simulated EMG amplifier.

Logging
    liblsl logs to stderr (INFO lines on start, ERR when a stream breaks off). soie sets
    liblsl's configuration before its first LSL call (:func:`configure_lsl`, through
    ``pylsl.set_config_content``) with ``[log] level = -3`` (fatal only), so that nothing
    reaches stderr unless asked: pass ``log_level`` (-3 fatal ... 0 info ... 9 verbose) or
    ``log_file`` (then the log goes to that file and none to stderr), or put a ``[log]``
    section in your own ``lsl_api.cfg``. The configuration is read once per process, on the
    first LSL call, so it must be set before any stream is opened.
Networks without multicast
    Streams are found by multicast. Where the network blocks it (many institutional and
    wireless networks), list the computers in ``[lab] KnownPeers = {192.168.1.10, amp-pc}``
    of an ``lsl_api.cfg`` (found through the ``LSLAPICFG`` environment variable, the working
    folder, ``~/lsl_api/lsl_api.cfg`` or ``/etc/lsl_api/lsl_api.cfg``, in that order), or
    pass ``known_peers`` to :func:`configure_lsl`. soie keeps the rest of your file.
Platform
    The liblsl bundled in pylsl's Linux wheels needs glibc >= 2.35 (Ubuntu 22.04, Debian 12
    or newer). On an older system install liblsl (conda-forge, or a release of
    github.com/sccn/liblsl) and point ``PYLSL_LIB`` at it.
"""

from __future__ import annotations

import configparser
import io
import math
import os
import platform
import sys
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from soie._errors import InputError
from soie.data.streams import DEFAULT_EMG_CHANNELS, emg_unit_scale, select_emg_channels

__all__ = [
    "QUIET_LOG_LEVEL",
    "EmgChunk",
    "EmgInlet",
    "StreamLost",
    "configure_lsl",
    "liblsl_problem",
    "local_clock_s",
    "lsl_config_text",
    "parse_emg_source",
    "require_pylsl",
]

FloatArray = NDArray[np.float64]

#: liblsl's quietest log level (fatal messages only), soie's default.
QUIET_LOG_LEVEL = -3
_CONFIG_FILES = ("lsl_api.cfg", "~/lsl_api/lsl_api.cfg", "/etc/lsl_api/lsl_api.cfg")
_SCOPES = ("machine", "link", "site", "organization", "global")
_STATE: dict[str, Any] = {"problem": None, "checked": False, "applied": None, "used": False}


class StreamLost(RuntimeError):
    """An LSL stream's outlet went away (its app closed or crashed, or its computer left).

    The message names the stream and how many samples had arrived; a session marks the
    trial invalid with it. A lost stream is never reconnected (``recover=False``).
    """


def liblsl_problem() -> str | None:
    """Why LSL cannot be used here, or None when pylsl imports and liblsl loads.

    Returns
    -------
    str or None
        One line: pylsl missing (install the ``lsl`` extra), or liblsl failing to load (with
        the glibc >= 2.35 requirement of the bundled library when this system's is older).
    """
    if not _STATE["checked"]:
        _STATE["checked"] = True
        try:
            import pylsl

            pylsl.library_version()
        except ImportError:
            _STATE["problem"] = "pylsl is not installed: pip install 'soie[lsl]'"
        except (OSError, RuntimeError, AttributeError) as exc:
            libc, version = platform.libc_ver()
            old = libc == "glibc" and tuple(int(v) for v in version.split(".")[:2]) < (2, 35)
            hint = (
                f"the liblsl bundled in pylsl needs glibc >= 2.35 and this system has {version}"
                if old
                else "check that pylsl's wheel matches this platform"
            )
            first = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
            _STATE["problem"] = (
                f"liblsl cannot be loaded ({first}): {hint}; or install liblsl and set PYLSL_LIB"
            )
    return _STATE["problem"]


def _user_config() -> tuple[configparser.ConfigParser, str | None]:
    """The lsl_api.cfg liblsl itself would read (same search order), parsed."""
    parser = configparser.ConfigParser(
        interpolation=None, strict=False, comment_prefixes=(";", "#"), inline_comment_prefixes=";"
    )
    parser.optionxform = str  # type: ignore[assignment,method-assign]
    candidates = [os.environ["LSLAPICFG"]] if os.environ.get("LSLAPICFG") else []
    for name in [*candidates, *_CONFIG_FILES]:
        path = Path(name).expanduser()
        if path.is_file():
            try:
                parser.read(path, encoding="utf-8")
            except (configparser.Error, UnicodeDecodeError) as exc:
                first = str(exc).splitlines()[0]
                raise InputError(f"LSL configuration {path} cannot be read: {first}") from None
            return parser, str(path)
    return parser, None


def lsl_config_text(
    *,
    log_level: int | None = None,
    log_file: str | os.PathLike[str] | None = None,
    known_peers: Sequence[str] | None = None,
    resolve_scope: str | None = None,
) -> str:
    """The liblsl configuration that :func:`configure_lsl` would apply (INI text).

    The base is your own ``lsl_api.cfg`` (found as liblsl finds it, see the module's
    docstring), kept as it is except for what is passed here. Without ``log_level`` and
    ``log_file``, and without a ``[log]`` section in your file, the log level is
    :data:`QUIET_LOG_LEVEL`: nothing but a fatal error reaches stderr.

    Parameters
    ----------
    log_level : int, optional
        liblsl's ``[log] level``: -3 fatal, -2 errors, -1 warnings, 0 info, 1..9 more detail.
    log_file : str or path, optional
        Write the log to this file (appending) at ``log_level`` and nothing to stderr.
    known_peers : sequence of str, optional
        Host names or addresses to query directly, ``[lab] KnownPeers``: for a network
        without multicast.
    resolve_scope : {"machine", "link", "site", "organization", "global"}, optional
        ``[multicast] ResolveScope``: how far stream discovery reaches.

    Returns
    -------
    str
        INI text: sections ``[log]``, ``[lab]``, ``[multicast]`` and any others of your file.

    Raises
    ------
    InputError
        For a bad level, peer or scope, or an unreadable ``lsl_api.cfg``.
    """
    parser, _ = _user_config()
    if log_level is not None or log_file is not None or not parser.has_section("log"):
        level = QUIET_LOG_LEVEL if log_level is None else log_level
        if isinstance(level, bool) or not isinstance(level, int) or not -3 <= level <= 9:
            raise InputError(f"LSL log_level must be an integer in -3..9, got {log_level!r}")
        parser.remove_section("log")
        parser["log"] = {"level": str(level)}
        if log_file is not None:
            parser["log"]["file"] = str(Path(log_file).expanduser())
    if known_peers is not None:
        peers = [str(p).strip() for p in known_peers]
        if not all(peers) or any(c in p for p in peers for c in "{},; "):
            raise InputError(f"LSL known_peers must be host names or addresses, got {peers!r}")
        if not parser.has_section("lab"):
            parser.add_section("lab")
        parser["lab"]["KnownPeers"] = "{" + ", ".join(peers) + "}"
    if resolve_scope is not None:
        if resolve_scope not in _SCOPES:
            raise InputError(f"LSL resolve_scope must be one of {', '.join(_SCOPES)}")
        if not parser.has_section("multicast"):
            parser.add_section("multicast")
        parser["multicast"]["ResolveScope"] = resolve_scope
    buf = io.StringIO()
    parser.write(buf)
    return buf.getvalue()


def configure_lsl(
    *,
    log_level: int | None = None,
    log_file: str | os.PathLike[str] | None = None,
    known_peers: Sequence[str] | None = None,
    resolve_scope: str | None = None,
) -> str:
    """Set liblsl's configuration for this process, before its first LSL stream.

    Applies :func:`lsl_config_text` through ``pylsl.set_config_content`` (or, with a pylsl
    that lacks it, a temporary file named by ``LSLAPICFG``). soie calls it with no arguments
    (quiet) before its first LSL call, unless it was called already. liblsl reads its
    configuration once per process: this loads it at once, and a later call with other
    values raises.

    Parameters
    ----------
    log_level : int, optional
        liblsl's ``[log] level``: -3 fatal, -2 errors, -1 warnings, 0 info, 1..9 more detail.
    log_file : str or path, optional
        Write the log to this file (appending) at ``log_level`` and nothing to stderr.
    known_peers : sequence of str, optional
        Host names or addresses to query directly, ``[lab] KnownPeers``: for a network
        without multicast.
    resolve_scope : {"machine", "link", "site", "organization", "global"}, optional
        ``[multicast] ResolveScope``: how far stream discovery reaches.

    Returns
    -------
    str
        The configuration handed to liblsl.

    Raises
    ------
    InputError
        As :func:`lsl_config_text`; when LSL cannot be used here; or for a configuration
        other than the one already loaded in this process.
    """
    text = lsl_config_text(
        log_level=log_level, log_file=log_file, known_peers=known_peers, resolve_scope=resolve_scope
    )
    if _STATE["used"]:
        if text == _STATE["applied"]:
            return text
        raise InputError(
            "liblsl's configuration is already loaded in this process and it reads it only "
            "once: call configure_lsl once, before the first LSL stream"
        )
    problem = liblsl_problem()
    if problem is not None:
        raise InputError(problem)
    import pylsl

    try:
        pylsl.set_config_content(text)
    except (AttributeError, NotImplementedError):
        fd, path = tempfile.mkstemp(prefix="soie-lsl-", suffix=".cfg")
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        os.environ["LSLAPICFG"] = path
    # Load it now. With a log file, loguru announces the file on stderr before liblsl turns
    # stderr off: that one line goes to /dev/null.
    saved = None
    if log_file is not None:
        sys.stderr.flush()
        saved = os.dup(2)
        null = os.open(os.devnull, os.O_WRONLY)
        os.dup2(null, 2)
        os.close(null)
    try:
        pylsl.protocol_version()
    finally:
        if saved is not None:
            os.dup2(saved, 2)
            os.close(saved)
    _STATE["applied"] = text
    _STATE["used"] = True
    return text


def require_pylsl() -> Any:
    """The ``pylsl`` module, with liblsl configured (quiet by default) before its first use.

    Returns
    -------
    module
        ``pylsl``.

    Raises
    ------
    InputError
        With :func:`liblsl_problem`'s line when LSL cannot be used here.
    """
    problem = liblsl_problem()
    if problem is not None:
        raise InputError(problem)
    if _STATE["applied"] is None:
        configure_lsl()
    _STATE["used"] = True
    import pylsl

    return pylsl


def _lost_error(lsl: Any) -> type[BaseException]:
    return getattr(lsl, "LostError", None) or lsl.util.LostError


def local_clock_s() -> float:
    """The local LSL clock, s: the clock of every timestamp here (monotonic, any origin)."""
    return float(require_pylsl().local_clock())


def parse_emg_source(text: str) -> str:
    """The stream name of ``--emg lsl:NAME``.

    Parameters
    ----------
    text : str
        ``lsl:`` and the LSL stream's name.

    Returns
    -------
    str
        The name.

    Raises
    ------
    InputError
        For another form.
    """
    scheme, sep, name = str(text).partition(":")
    if scheme != "lsl" or not sep or not name.strip():
        raise InputError(f"EMG source {text!r} is not lsl:NAME (an LSL stream's name)")
    return name.strip()


@dataclass(frozen=True)
class EmgChunk:
    """EMG samples pulled from an inlet, in order of arrival.

    Attributes
    ----------
    timestamps_s : ndarray, shape (n,)
        LSL timestamps (s, local LSL clock), non-decreasing across chunks.
    emg_mV : ndarray, shape (n, 2)
        Flexor and extensor EMG (mV), exactly the values received.
    """

    timestamps_s: FloatArray
    emg_mV: FloatArray

    @property
    def n_samples(self) -> int:
        """Number of samples."""
        return int(self.timestamps_s.shape[0])


class EmgInlet:
    """The flexor and extensor EMG of one LSL stream, pulled with LSL timestamps.

    Parameters
    ----------
    name : str
        The stream's name; its type must be ``EMG``.
    channels : (str or int, str or int)
        Flexor and extensor channel, labels or 0-based indices (default the first two).
    timeout_s : float
        How long to look for the stream and connect to it, s.
    max_buffer_s : float
        How much EMG the inlet holds between pulls, s (older samples are dropped by liblsl).

    Attributes
    ----------
    name : str
        The stream's name.
    fs_hz : float
        Its nominal sampling rate, Hz (0 for an irregular stream).
    channels : (int, int)
        The indices read.
    received : int
        Samples pulled so far.
    lost_reason : str or None
        Why the stream was lost, once it was.

    Raises
    ------
    InputError
        When no stream of that name is found in time, it is not of type EMG, it carries
        strings, or the channels are not in it.
    """

    def __init__(
        self,
        name: str,
        channels: tuple[str | int, str | int] = DEFAULT_EMG_CHANNELS,
        *,
        timeout_s: float = 5.0,
        max_buffer_s: float = 60.0,
    ) -> None:
        lsl = require_pylsl()
        self.name = name
        self.received = 0
        self.lost_reason: str | None = None
        found = lsl.resolve_byprop("name", name, 1, float(timeout_s))
        if not found:
            raise InputError(
                f"no LSL stream named {name!r} found within {timeout_s:g} s: is the "
                "amplifier's LSL app running? Without multicast set KnownPeers (docs/howto/lab.md)"
            )
        info = found[0]
        if info.type().strip().upper() != "EMG":
            raise InputError(f"LSL stream {name!r} has type {info.type()!r}, not EMG")
        if info.channel_format() == lsl.cf_string:
            raise InputError(f"LSL stream {name!r} carries strings, not EMG samples")
        flags = lsl.proc_clocksync | lsl.proc_monotonize
        buflen = max(1, math.ceil(max_buffer_s))
        self._inlet: Any = lsl.StreamInlet(
            info, max_buflen=buflen, recover=False, processing_flags=flags
        )
        self._lost = _lost_error(lsl)
        try:
            full = self._inlet.info(float(timeout_s))
            self._inlet.open_stream(float(timeout_s))
        except Exception as exc:
            self._inlet = None
            raise InputError(f"cannot connect to LSL stream {name!r}: {exc}") from None
        n = full.channel_count()
        self.channels = select_emg_channels(channels, full.get_channel_labels(), n, stream=name)
        units = full.get_channel_units() or [None] * n
        self._scale = np.array([emg_unit_scale(units[i]) for i in self.channels])
        self.fs_hz = float(full.nominal_srate())

    def pull(self, timeout_s: float = 0.0, max_samples: int = 4096) -> EmgChunk:
        """The samples that arrived since the last pull (possibly none).

        Parameters
        ----------
        timeout_s : float
            Wait up to this long (s) for ``max_samples`` samples; 0 returns what is there.
        max_samples : int
            Most samples returned at once.

        Returns
        -------
        EmgChunk
            Timestamps (s) and the two channels (mV); empty when nothing arrived.

        Raises
        ------
        StreamLost
            When the outlet is gone (now or before); nothing is made up in its place.
        """
        if self.lost_reason is not None or self._inlet is None:
            raise StreamLost(self.lost_reason or f"EMG inlet {self.name!r} is closed")
        try:
            data, ts = self._inlet.pull_chunk(
                timeout=float(timeout_s), max_samples=int(max_samples)
            )
        except self._lost:
            self.lost_reason = (
                f"EMG stream {self.name!r} was lost (its outlet closed or its computer went "
                f"away) after {self.received} samples"
            )
            raise StreamLost(self.lost_reason) from None
        stamps = np.array(ts, dtype=float)
        emg = np.empty((0, 2)) if not stamps.size else np.array(data, dtype=float)[:, self.channels]
        self.received += stamps.size
        return EmgChunk(timestamps_s=stamps, emg_mV=emg * self._scale)

    def close(self) -> None:
        """Disconnect from the stream. Idempotent."""
        inlet, self._inlet = self._inlet, None
        del inlet

    def __enter__(self) -> EmgInlet:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

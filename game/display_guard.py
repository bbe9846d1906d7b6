"""Losing the X display must not lose the session.

When the X server goes away (killed, the connection broken, the window's client killed)
Xlib calls its I/O error handler, whose default prints "X connection broken" and exits
the process at once: no Python exception, no ``finally``, nothing written. A fatal X
protocol error does the same through the error handler. ``guard_x11_display`` installs
handlers (through ctypes, libX11) that first call ``on_lost(reason)`` (the game keeps the
running session as cut short) and then end the process with ``EXIT_DISPLAY_LOST``: Xlib
allows no return from an I/O error handler. SDL sets its own handlers temporarily around
calls where it expects errors and restores ours after them.

Other video drivers (Wayland, Windows, the dummy driver) raise ``pygame.error`` instead,
which the game loop catches (``game.interactive``).
"""
from __future__ import annotations

import ctypes
import ctypes.util
import os
import sys
from typing import Callable

EXIT_DISPLAY_LOST = 3

_IO_HANDLER = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p)


class _XErrorEvent(ctypes.Structure):
    _fields_ = [("type", ctypes.c_int), ("display", ctypes.c_void_p), ("resourceid", ctypes.c_ulong),
                ("serial", ctypes.c_ulong), ("error_code", ctypes.c_ubyte), ("request_code", ctypes.c_ubyte),
                ("minor_code", ctypes.c_ubyte)]


_ERROR_HANDLER = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.POINTER(_XErrorEvent))
_installed: list = []  # the ctypes callbacks, kept alive as long as Xlib may call them


def guard_x11_display(on_lost: Callable[[str], None]) -> bool:
    """Install the X handlers (see the module text) when SDL drives an X11 window; returns
    whether they were installed."""
    import pygame

    if pygame.display.get_driver() != "x11":
        return False
    name = ctypes.util.find_library("X11")
    if name is None:
        return False
    x11 = ctypes.CDLL(name)

    def lost(reason: str) -> None:
        try:
            on_lost(reason)
        except BaseException as exc:  # the process ends anyway: say what could not be kept
            print(f"error: while keeping the session after '{reason}': {exc}", file=sys.stderr)
        print(f"play: {reason}; the session was kept as cut short", file=sys.stderr, flush=True)
        os._exit(EXIT_DISPLAY_LOST)

    def io_error(display) -> int:
        lost("display lost (the X connection broke)")
        return 0

    def protocol_error(display, event) -> int:
        e = event.contents
        lost(f"X error (code {e.error_code}, request {e.request_code}.{e.minor_code})")
        return 0

    io_cb, err_cb = _IO_HANDLER(io_error), _ERROR_HANDLER(protocol_error)
    x11.XSetIOErrorHandler.argtypes = [_IO_HANDLER]
    x11.XSetIOErrorHandler.restype = ctypes.c_void_p
    x11.XSetErrorHandler.argtypes = [_ERROR_HANDLER]
    x11.XSetErrorHandler.restype = ctypes.c_void_p
    x11.XSetIOErrorHandler(io_cb)
    x11.XSetErrorHandler(err_cb)
    _installed[:] = [x11, io_cb, err_cb]
    return True

#!/usr/bin/env python3
"""Drops a file on an X11 window by the XDND protocol, as a file manager
does: `xdnd_drop.py WINDOW_ID PATH` (python3-xlib). tests/window.rs runs it
under Xvfb on orrery's window.

The source announces text/uri-list (XdndEnter), hovers (XdndPosition),
serves the selection the target asks for (file://PATH), drops once the
target accepts (XdndStatus) and waits for XdndFinished."""
import sys
import time

from Xlib import X, display
from Xlib.protocol import event


def main():
    target_id, path = int(sys.argv[1], 0), sys.argv[2]
    d = display.Display()
    atom = d.intern_atom
    aware, enter, position, status, drop, finished = (
        atom("Xdnd" + n) for n in ("Aware", "Enter", "Position", "Status", "Drop", "Finished")
    )
    selection, copy, uri_list = atom("XdndSelection"), atom("XdndActionCopy"), atom("text/uri-list")
    source = d.screen().root.create_window(0, 0, 1, 1, 0, X.CopyFromParent)
    target = d.create_resource_object("window", target_id)
    prop = target.get_full_property(aware, X.AnyPropertyType)
    if prop is None:
        sys.exit(f"window {target_id:#x} is not XdndAware")
    version = min(int(prop.value[0]), 5)
    source.set_selection_owner(selection, X.CurrentTime)

    def send(kind, data):
        target.send_event(event.ClientMessage(window=target, client_type=kind, data=(32, data)))
        d.flush()

    send(enter, [source.id, version << 24, uri_list, 0, 0])
    send(position, [source.id, 0, (10 << 16) | 10, X.CurrentTime, copy])
    data = ("file://" + path + "\r\n").encode()
    served = accepted = dropped = False
    deadline = time.time() + 20
    while time.time() < deadline:
        if accepted and served and not dropped:
            # Let the target read the selection it asked for first.
            time.sleep(0.5)
            send(drop, [source.id, 0, X.CurrentTime, 0, 0])
            dropped = True
        if d.pending_events() == 0:
            time.sleep(0.01)
            continue
        ev = d.next_event()
        if ev.type == X.SelectionRequest:
            ev.requestor.change_property(ev.property, ev.target, 8, data)
            ev.requestor.send_event(
                event.SelectionNotify(
                    time=ev.time,
                    requestor=ev.requestor,
                    selection=ev.selection,
                    target=ev.target,
                    property=ev.property,
                )
            )
            d.flush()
            served = True
        elif ev.type == X.ClientMessage and ev.client_type == status:
            if not ev.data[1][1] & 1:
                sys.exit("the window refused the drop")
            accepted = True
        elif ev.type == X.ClientMessage and ev.client_type == finished:
            return
    sys.exit("no XdndFinished within 20 s")


main()

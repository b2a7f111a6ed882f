"""meshcat's server (its ZMQ-to-websocket bridge), every listening socket on 127.0.0.1:

    python -m vmscap.meshcat_server PARENT_PID

meshcat's own `meshcat-server` binds its ZMQ socket to 127.0.0.1 but its web server through
tornado's `Application.listen(port)`, which listens on every interface (0.0.0.0 and [::]): the
replay would be reachable from other machines. This runs the same bridge with `listen` given the
loopback address. It dies with its parent (`procs.die_with_parent`): a `kill -9` of vmscap takes it
along. It prints `zmq_url=...` and `web_url=...` on stdout, then nothing more (its stdout is closed,
so that a parent which stops reading never blocks it).
"""

from __future__ import annotations

import os
import signal
import sys

HOST = "127.0.0.1"


def main(argv) -> int:
    from .procs import die_with_parent

    die_with_parent(int(argv[0]) if argv else None, signal.SIGKILL)
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent stops it; SIGTERM still ends it
    from meshcat.servers import zmqserver

    class LoopbackBridge(zmqserver.ZMQWebSocketBridge):
        def make_app(self):
            app = super().make_app()
            listen = app.listen
            app.listen = lambda port, **kwargs: listen(port, address=HOST, **kwargs)
            return app

    bridge = LoopbackBridge(host=HOST)
    print(f"zmq_url={bridge.zmq_url}\nweb_url={bridge.web_url}", flush=True)
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)  # meshcat prints on connections and errors: nobody reads that
    sys.stdout = open(os.devnull, "w")
    bridge.run()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

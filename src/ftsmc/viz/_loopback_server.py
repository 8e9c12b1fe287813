"""meshcat's ZMQ/websocket bridge bound to 127.0.0.1 only (used by ``ftsmc replay --live``).

Usage: python -m ftsmc.viz._loopback_server PARENT_PID
Prints ``zmq_url=…`` and ``web_url=…``; exits on SIGTERM/SIGINT or when PARENT_PID is gone.
"""

import os
import signal
import sys


def main() -> None:
    import tornado.ioloop
    from meshcat.servers.zmqserver import ZMQWebSocketBridge

    parent = int(sys.argv[1]) if len(sys.argv) > 1 else os.getppid()

    class LoopbackBridge(ZMQWebSocketBridge):
        def make_app(self):
            app = super().make_app()
            listen = app.listen
            app.listen = lambda port, **kw: listen(port, address="127.0.0.1", **kw)
            return app

    bridge = LoopbackBridge(host="127.0.0.1")
    print(f"zmq_url={bridge.zmq_url}", flush=True)
    print(f"web_url={bridge.web_url}", flush=True)

    def stop(*_):
        tornado.ioloop.IOLoop.current().add_callback_from_signal(tornado.ioloop.IOLoop.current().stop)

    signal.signal(signal.SIGTERM, stop)
    signal.signal(signal.SIGINT, stop)

    def watch_parent():
        try:
            os.kill(parent, 0)
        except ProcessLookupError:
            tornado.ioloop.IOLoop.current().stop()

    tornado.ioloop.PeriodicCallback(watch_parent, 500).start()
    bridge.run()


if __name__ == "__main__":
    main()

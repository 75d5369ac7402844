#!/usr/bin/env python3
"""A TCP proxy that holds every byte for a fixed time in each direction: the link latency
of the farm's network benchmark (farm_network.py --delay-ms), since this kernel has no
`netem`. Written by hand because no Debian or PyPI package here does this without netem.
Order is kept; bandwidth is whatever the links beneath allow (tbf shapes those). The TCP
handshake with the proxy itself is not delayed: a new connection pays the delay from its
first bytes on.

  delay_proxy.py LISTEN_HOST:PORT TARGET_HOST:PORT DELAY_MS

PORT 0 takes a free port. Prints "listening on PORT" on stdout once bound, then serves
until killed.
"""
from __future__ import annotations

import asyncio
import sys


# Chunks held at most (of up to 64 kB each): when the far side reads slower than this side
# sends, reading stops, and TCP pushes back on the sender as a link would.
HELD_CHUNKS = 64


async def forward(reader: asyncio.StreamReader, writer: asyncio.StreamWriter, delay: float) -> None:
    """Copies reader to writer, each chunk sent `delay` seconds after it arrived."""
    loop = asyncio.get_running_loop()
    queue: asyncio.Queue = asyncio.Queue(maxsize=HELD_CHUNKS)

    async def send() -> None:
        while True:
            due, data = await queue.get()
            wait = due - loop.time()
            if wait > 0:
                await asyncio.sleep(wait)
            if not data:  # the other side closed its half: so does this one
                if writer.can_write_eof():
                    writer.write_eof()
                return
            writer.write(data)
            await writer.drain()

    sender = asyncio.create_task(send())
    try:
        while not sender.done():  # a sender that failed (the far side went away) ends this too
            data = await reader.read(1 << 16)
            await queue.put((loop.time() + delay, data))
            if not data:
                break
        await sender
    finally:
        sender.cancel()


async def serve(listen: str, target: str, delay: float) -> None:
    t_host, t_port = target.rsplit(":", 1)

    async def connection(c_reader: asyncio.StreamReader, c_writer: asyncio.StreamWriter) -> None:
        try:
            s_reader, s_writer = await asyncio.open_connection(t_host, int(t_port))
        except OSError:
            c_writer.close()
            return
        both = [asyncio.create_task(forward(c_reader, s_writer, delay)),
                asyncio.create_task(forward(s_reader, c_writer, delay))]
        try:
            await asyncio.gather(*both)
        except (ConnectionError, OSError):
            pass
        finally:
            for task in both:
                task.cancel()
            for w in (c_writer, s_writer):
                w.close()

    host, port = listen.rsplit(":", 1)
    server = await asyncio.start_server(connection, host, int(port))
    print(f"listening on {server.sockets[0].getsockname()[1]}", flush=True)
    async with server:
        await server.serve_forever()


def main() -> None:
    if len(sys.argv) != 4:
        sys.exit(__doc__)
    try:
        delay = float(sys.argv[3]) / 1000
    except ValueError:
        sys.exit(f"delay_proxy.py: DELAY_MS: expected a number, found {sys.argv[3]!r}")
    for what, address in (("LISTEN", sys.argv[1]), ("TARGET", sys.argv[2])):
        host, _, port = address.rpartition(":")
        if not host or not port.isdigit() or int(port) > 65535:
            sys.exit(f"delay_proxy.py: {what}: expected HOST:PORT, found {address!r}")
    asyncio.run(serve(sys.argv[1], sys.argv[2], delay))


if __name__ == "__main__":
    main()

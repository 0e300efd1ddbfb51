"""OpenViBE TCP tagging: the rig's client against a server that speaks the protocol."""

import socket
import struct

import pytest

from errp.processes import free_port
from rig.errors import RigError
from rig.openvibe_tcp import TCPTagClient, TCPTaggingServer


def test_tags_arrive_as_three_little_endian_uint64_in_order():
    with TCPTaggingServer(port=0) as server:
        client = TCPTagClient("127.0.0.1", server.port)
        for code in (1, 2, 2**53 - 1, 2**63 + 5):
            client.send(code)
        tags = server.wait_for(4, timeout=5)
        client.close()
    assert [t.code for t in tags] == [1, 2, 2**53 - 1, 2**63 + 5]
    assert all(t.timestamp == 0 for t in tags)  # 0: the server stamps on arrival
    assert [t.arrival for t in tags] == sorted(t.arrival for t in tags)


def test_the_server_reads_frames_split_across_packets_and_refuses_a_bad_frame():
    with TCPTaggingServer(port=0) as server:
        sock = socket.create_connection(("127.0.0.1", server.port))
        frame = struct.pack("<QQQ", 0, 77, 0)
        sock.sendall(frame[:5])
        sock.sendall(frame[5:] + struct.pack("<QQQ", 9, 1, 0))  # reserved field must be 0
        server.wait_for(1, timeout=5)
        sock.close()
        assert [t.code for t in server.tags] == [77]
        for _ in range(50):
            if server.errors:
                break
            server.wait_for(2, timeout=0.05)
        assert server.errors and "reserved" in server.errors[0]


def test_no_server_is_a_clear_error_before_anything_starts():
    port = free_port()
    with pytest.raises(RigError, match=rf"no OpenViBE TCP tagging server at 127.0.0.1:{port}"):
        TCPTagClient("127.0.0.1", port, timeout=1.0)

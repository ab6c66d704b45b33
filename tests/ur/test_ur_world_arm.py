"""The emulator over the simulated world's arm (``WorldArm``, what ``cranifsm emulate`` serves): a plain
RTDE client built on our codec reads the world's joints and, through the control script's registers,
commands them; the world's injected faults show on the wire. The emulator runs in this process here:
the client is plain Python (ur-rtde would hold the GIL while it waits)."""

from __future__ import annotations

import socket
import time
from collections.abc import Iterator

import numpy as np
import pytest
from test_ur_control_script import SCRIPT_HEAD
from urrig import free_loopback_host

from drivers.sim.world import SimWorld
from drivers.ur import rtde_codec as rc
from drivers.ur.emulated_arm import SAFETY_NORMAL, SAFETY_PROTECTIVE_STOP, WorldArm
from drivers.ur.emulator import URControllerEmulator
from drivers.ur.model import UR5E_HOME_RAD, ur5e_model
from drivers.world import FaultSpec, Scenario, SkullSpec, WorldSetup

pytestmark = pytest.mark.timeout(60)
WAIT_S = 5.0
OUTPUTS = ["timestamp", "actual_q", "safety_mode", "runtime_state", "output_int_register_0"]
INPUTS = ["input_int_register_0", *(f"input_double_register_{i}" for i in range(8))]


def world(faults: list[FaultSpec] | None = None) -> SimWorld:
    setup = WorldSetup(
        skull=SkullSpec(path_mm=6, thickness_mm=[(0, 5.5), (6, 5.5)], surface_mm=[(0, 0), (6, 0)]),
        scenario=Scenario(faults=faults or []),
        entry_point_m=(-0.492, -0.133, 0.25),
        feed_direction=(1.0, 0.0, 0.0),
        seed=1,
        loop_rate_hz=200.0,
    )
    return SimWorld(setup, ur5e_model((0.0, 0.0, 0.15)))


class Client:
    """A minimal RTDE client on our codec."""

    def __init__(self, host: str, port: int) -> None:
        self.sock = socket.create_connection((host, port), timeout=WAIT_S)
        self.reader = rc.PacketReader()
        self.pending: list[rc.Packet] = []

    def request(self, packet: bytes, kind: int) -> rc.Packet:
        self.sock.sendall(packet)
        return self.next(kind)

    def next(self, kind: int) -> rc.Packet:
        end = time.monotonic() + WAIT_S
        while True:
            while self.pending:
                packet = self.pending.pop(0)
                if packet.type == kind:
                    return packet
            assert time.monotonic() < end, f"no RTDE message {chr(kind)!r}"
            self.pending.extend(self.reader.feed(self.sock.recv(65536)))

    def latest(self, recipe: rc.Recipe) -> dict[str, rc.Value]:
        """A data package received after this call."""
        self.pending.clear()
        self.next(rc.DATA_PACKAGE)
        return rc.decode_data(self.next(rc.DATA_PACKAGE).payload, recipe)


@pytest.fixture
def served() -> Iterator[tuple[SimWorld, URControllerEmulator, Client, rc.Recipe, rc.Recipe]]:
    w = world()
    emulator = URControllerEmulator(
        WorldArm(w), host=free_loopback_host(), dashboard_port=0, script_port=0, rtde_port=0
    )
    emulator.start()
    client = Client(emulator.host, emulator.ports["rtde"])
    try:
        assert rc.decode_accepted(
            client.request(rc.encode_protocol_request(), rc.REQUEST_PROTOCOL_VERSION).payload
        )
        rid, types = rc.decode_setup_reply(
            client.request(rc.encode_output_setup(500.0, OUTPUTS), rc.SETUP_OUTPUTS).payload
        )
        outputs = rc.Recipe.of(rid, OUTPUTS, types)
        iid, itypes = rc.decode_setup_reply(
            client.request(rc.encode_input_setup(INPUTS), rc.SETUP_INPUTS).payload
        )
        inputs = rc.Recipe.of(iid, INPUTS, itypes)
        assert rc.decode_accepted(client.request(rc.encode_packet(rc.START), rc.START).payload)
        yield w, emulator, client, outputs, inputs
    finally:
        client.sock.close()
        emulator.close()


def upload_script(emulator: URControllerEmulator) -> None:
    with socket.create_connection((emulator.host, emulator.ports["script"]), timeout=WAIT_S) as sock:
        sock.sendall(SCRIPT_HEAD.replace("24    global", "0    global").encode())
    end = time.monotonic() + WAIT_S
    while not emulator.program.running:
        assert time.monotonic() < end, "the script did not start"
        time.sleep(0.01)


def test_the_world_arms_joints_are_on_the_wire(served: tuple) -> None:
    w, _, client, outputs, _ = served
    values = client.latest(outputs)
    assert values["actual_q"] == pytest.approx(UR5E_HOME_RAD)
    assert values["safety_mode"] == SAFETY_NORMAL and values["runtime_state"] == 1
    w.arm.positions_rad[0] = 0.25
    assert client.latest(outputs)["actual_q"][0] == pytest.approx(0.25)


def test_speedj_through_the_registers_commands_the_world_arm(served: tuple) -> None:
    w, emulator, client, outputs, inputs = served
    upload_script(emulator)
    # The script's thread sets "ready" after it starts running: wait for it as the driver does.
    end = time.monotonic() + WAIT_S
    while client.latest(outputs)["output_int_register_0"] != 1:  # ready
        assert time.monotonic() < end, "the script never said ready"
    client.sock.sendall(rc.encode_data(inputs, [9, 0.1, 0.0, 0.0, 0.0, 0.0, -0.2, 10.0, 0.002]))
    end = time.monotonic() + WAIT_S
    while w.arm.command_rad_s[0] != pytest.approx(0.1):
        assert time.monotonic() < end, "the world arm never got the speed"
        time.sleep(0.005)
    assert w.arm.command_rad_s[5] == pytest.approx(-0.2)
    client.sock.sendall(rc.encode_data(inputs, [15, 10.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]))  # speedStop
    end = time.monotonic() + WAIT_S
    while client.latest(outputs)["output_int_register_0"] != 2:  # done
        assert time.monotonic() < end
    assert np.all(np.array(w.arm.command_rad_s) == 0.0)


def test_the_worlds_arm_fault_is_a_protective_stop_on_the_wire() -> None:
    w = world([FaultSpec(kind="arm_fault", phase="idle", at_s=0.0, duration_s=10.0)])
    w.enter_phase("idle", 0.0)
    with URControllerEmulator(
        WorldArm(w), host=free_loopback_host(), dashboard_port=0, script_port=0, rtde_port=0
    ) as emulator:
        client = Client(emulator.host, emulator.ports["rtde"])
        client.request(rc.encode_protocol_request(), rc.REQUEST_PROTOCOL_VERSION)
        rid, types = rc.decode_setup_reply(
            client.request(rc.encode_output_setup(500.0, ["safety_mode"]), rc.SETUP_OUTPUTS).payload
        )
        client.request(rc.encode_packet(rc.START), rc.START)
        assert (
            client.latest(rc.Recipe.of(rid, ["safety_mode"], types))["safety_mode"] == SAFETY_PROTECTIVE_STOP
        )
        client.sock.close()

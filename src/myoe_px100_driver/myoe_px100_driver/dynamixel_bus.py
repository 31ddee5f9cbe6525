"""A Dynamixel Protocol 2.0 bus through dynamixel-sdk: ping, read, write, group sync read and
write, reboot; every transaction retried a bounded number of times and every failure named by
servo ID. ROS-free.

dynamixel-sdk 4.1.0's `Protocol2PacketHandler.txPacket` calls `addStuffing` but ignores its
result, so a packet whose payload holds FF FF FD goes out unstuffed and a servo reads a header
there. `StuffingPacketHandler` transmits the stuffed packet instead.
"""

from __future__ import annotations

import termios
import threading

import dynamixel_sdk as sdk
import serial
from dynamixel_sdk import protocol2_packet_handler as p2

from myoe_robot_interface.hardware.backend import SerialFault

CAUSES = ("check that the arm's power supply is on (12 V), that the baud rate matches the "
          "servos' (PincherX-100: 1000000), that each servo has its ID of the robot config, that "
          "the U2D2 adapter is plugged in and is the port given, and that no other program holds "
          "the port")
CORRUPTION_CAUSES = ("the servos answer, but their replies arrive damaged (bad checksum or "
                     "framing): check the bus cable and its connectors at every servo, keep it "
                     "away from motor power lines, and check that nothing else writes to the "
                     "port; a lower baud rate is more robust to noise")


class DynamixelError(SerialFault):
    """A bus transaction failed after its retries (servo_id names the servo when known);
    `corrupt`: a reply came back damaged in at least one try (the servo is there, the line is
    not clean), where silence in every try means the servo does not answer at all."""

    def __init__(self, message: str, servo_id: int | None = None, link_lost: bool = False,
                 corrupt: bool = False, silent: tuple[int, ...] = ()) -> None:
        super().__init__(message, servo_id, link_lost)
        self.corrupt = corrupt
        self.silent = silent  # a sync read's servos that answer no ping


class StuffingPacketHandler(p2.Protocol2PacketHandler):
    """Protocol 2.0 packet handler that transmits the byte-stuffed packet (see module doc)."""

    def txPacket(self, port, txpacket):  # noqa: N802 (the SDK's name)
        if port.is_using:
            return sdk.COMM_PORT_BUSY
        port.is_using = True
        txpacket[:] = self.addStuffing(list(txpacket))
        total = sdk.DXL_MAKEWORD(txpacket[p2.PKT_LENGTH_L], txpacket[p2.PKT_LENGTH_H]) + 7
        if total > p2.TXPACKET_MAX_LEN:
            port.is_using = False
            return sdk.COMM_TX_ERROR
        txpacket[0:4] = [0xFF, 0xFF, 0xFD, 0x00]
        crc = self.updateCRC(0, txpacket, total - 2)
        txpacket[total - 2], txpacket[total - 1] = sdk.DXL_LOBYTE(crc), sdk.DXL_HIBYTE(crc)
        port.clearPort()
        if port.writePort(bytes(txpacket[:total])) != total:
            port.is_using = False
            return sdk.COMM_TX_FAIL
        return sdk.COMM_SUCCESS


class _PortHandler(sdk.PortHandler):
    """dynamixel-sdk's port with the reply timeout's latency term as a setting: the SDK waits
    2 x its module-wide LATENCY_TIMER (16 ms, an FTDI adapter's default) + 2 ms + the bytes'
    time. A longer latency suits an adapter left at a slow timer or an emulator on a busy CPU."""

    def __init__(self, port: str, latency_ms: float) -> None:
        super().__init__(port)
        self.latency_ms = float(latency_ms)

    def setPacketTimeout(self, packet_length):  # noqa: N802 (the SDK's name)
        self.packet_start_time = self.getCurrentTime()
        self.packet_timeout = (self.tx_time_per_byte * packet_length + self.latency_ms * 2.0
                               + 2.0)


class _StatusKeepingSyncRead(sdk.GroupSyncRead):
    """The SDK's group sync read, keeping each servo's status error byte (the SDK drops it):
    its alert bit says the servo has a hardware error, so the cyclic read reports one at no
    extra bus cost."""

    def rxPacket(self):  # noqa: N802 (the SDK's name)
        self.last_result = False
        self.errors: dict[int, int] = {}
        if not self.data_dict:
            return sdk.COMM_NOT_AVAILABLE
        for dxl_id in self.data_dict:
            self.data_dict[dxl_id], result, error = self.ph.readRx(self.port, dxl_id,
                                                                   self.data_length)
            if result != sdk.COMM_SUCCESS:
                return result
            self.errors[dxl_id] = error
        self.last_result = True
        return sdk.COMM_SUCCESS


def _tally(failures: list[str]) -> str:
    """Each distinct failure of the tries once, first seen first, with its count when > 1: a
    corrupted reply and a late one are different faults and the user should see both."""
    counts = {text: failures.count(text) for text in dict.fromkeys(failures)}
    return "; ".join(text if n == 1 else f"{text} (x{n})" for text, n in counts.items())


class DynamixelBus:
    """One serial port with servos on it. Methods raise DynamixelError."""

    def __init__(self, port: str, baud_rate: int = 1_000_000, retries: int = 3,
                 packet_handler: p2.Protocol2PacketHandler | None = None,
                 latency_ms: float = 16.0) -> None:
        if retries < 0:
            raise ValueError(f"retries must not be negative, got {retries}")
        if latency_ms <= 0:
            raise ValueError(f"latency_ms must be positive, got {latency_ms}")
        self.port_name, self.baud_rate, self.retries = port, int(baud_rate), retries
        self.port = _PortHandler(port, latency_ms)
        self.ph = packet_handler or StuffingPacketHandler()
        self.lock = threading.RLock()
        self.stats = {"transactions": 0, "retries": 0, "errors": 0, "hardware_alerts": 0}
        self.alerts: set[int] = set()  # servos whose status carries the hardware-error bit
        self.low_latency = False
        self.on_retry = None
        self.names: dict[int, str] = {}  # servo ID -> joint, for messages

    def open(self) -> None:
        if self.port.getCFlagBaud(self.baud_rate) <= 0:
            raise ValueError(f"baud rate {self.baud_rate} is not one dynamixel-sdk can set")
        try:
            self.port.setBaudRate(self.baud_rate)  # opens the port at this rate
        except (serial.SerialException, OSError) as err:
            raise DynamixelError(f"cannot open {self.port_name}: {err} ({CAUSES}; on Linux the "
                                 "user needs the 'dialout' group)", link_lost=True) from None
        try:  # FTDI adapters answer 16 ms late without it; pseudo-terminals refuse the ioctl
            self.port.ser.set_low_latency_mode(True)
            self.low_latency = True
        except (ValueError, OSError, AttributeError):
            self.low_latency = False

    def close(self) -> None:
        with self.lock:
            if self.port.is_open:
                try:
                    self.port.closePort()
                except (serial.SerialException, OSError, termios.error):
                    pass

    # --- transactions ------------------------------------------------------------------------

    def _run(self, what: str, servo_id: int | None, call):
        """Run `call()` -> (value, comm result, status error) with retries."""
        with self.lock:
            failures: list[str] = []
            corrupt = False
            for attempt in range(self.retries + 1):
                self.stats["transactions"] += 1
                try:
                    value, result, error = call()
                except (serial.SerialException, OSError, termios.error, TypeError) as err:
                    self.port.is_using = False
                    self.stats["errors"] += 1
                    raise DynamixelError(f"{what}: serial link to {self.port_name} lost ({err})",
                                         servo_id, link_lost=True) from None
                if result == sdk.COMM_SUCCESS:
                    self._note_status(servo_id, error, what)
                    return value
                text = self.ph.getTxRxResult(result)
                failures.append(text)
                corrupt |= result == sdk.COMM_RX_CORRUPT
                if attempt < self.retries:
                    self.stats["retries"] += 1
                    if self.on_retry is not None:
                        self.on_retry(f"{what}: {text} (servo {servo_id}); retry {attempt + 1}"
                                      f"/{self.retries}")
            self.stats["errors"] += 1
            raise DynamixelError(f"{what}: {_tally(failures)} after {self.retries + 1} tries",
                                 servo_id, corrupt=corrupt)

    def _note_alert(self, servo_id: int, error: int) -> None:
        if error & p2.ERRBIT_ALERT:
            self.stats["hardware_alerts"] += 1
            self.alerts.add(servo_id)
        elif servo_id in self.alerts and error == 0:
            self.alerts.discard(servo_id)

    def _note_status(self, servo_id: int | None, error: int, what: str) -> None:
        if servo_id is None:
            return
        self._note_alert(servo_id, error)
        if error & ~p2.ERRBIT_ALERT:
            self.stats["errors"] += 1
            alert = " (and it flags a hardware error)" if error & p2.ERRBIT_ALERT else ""
            raise DynamixelError(f"{what}: servo {servo_id} refused: "
                                 f"{self.ph.getRxPacketError(error & ~p2.ERRBIT_ALERT)}{alert}",
                                 servo_id)

    def ping(self, servo_id: int) -> int:
        """The servo's model number."""
        return self._run(f"ping of servo {servo_id}", servo_id,
                         lambda: self.ph.ping(self.port, servo_id))

    def answers(self, servo_id: int) -> bool:
        """One ping, no retry: whether the servo answers now (a lost one, tick by tick)."""
        with self.lock:
            try:
                _, result, _ = self.ph.ping(self.port, servo_id)
            except (serial.SerialException, OSError, termios.error, TypeError) as err:
                self.port.is_using = False
                raise DynamixelError(f"ping of servo {servo_id}: serial link to "
                                     f"{self.port_name} lost ({err})", servo_id,
                                     link_lost=True) from None
            return result == sdk.COMM_SUCCESS

    def missing(self, servo_ids: list[int]) -> list[int]:
        """The IDs that do not answer a ping (each with its retries): silent in every try."""
        return self.probe(servo_ids)[0]

    def probe(self, servo_ids: list[int]) -> tuple[list[int], list[int]]:
        """Ping each of `servo_ids` (with retries): the silent ones, and those that answered
        only with damaged replies."""
        silent, damaged = [], []
        for servo_id in servo_ids:
            try:
                self.ping(servo_id)
            except DynamixelError as err:
                if err.link_lost:
                    raise
                (damaged if err.corrupt else silent).append(servo_id)
        return silent, damaged

    def _named(self, servo_ids: list[int]) -> str:
        return ", ".join(f"{self.names[i]} (ID {i})" if i in self.names else str(i)
                         for i in servo_ids)

    def read(self, servo_id: int, address: int, size: int) -> int:
        calls = {1: self.ph.read1ByteTxRx, 2: self.ph.read2ByteTxRx, 4: self.ph.read4ByteTxRx}
        return self._run(f"read of {size} bytes at {address} from servo {servo_id}", servo_id,
                         lambda: calls[size](self.port, servo_id, address))

    def write(self, servo_id: int, address: int, size: int, value: int) -> None:
        calls = {1: self.ph.write1ByteTxRx, 2: self.ph.write2ByteTxRx,
                 4: self.ph.write4ByteTxRx}
        value = int(value) & ((1 << 8 * size) - 1)
        self._run(f"write of {value} at {address} to servo {servo_id}", servo_id,
                  lambda: (None, *calls[size](self.port, servo_id, address, value)))

    def reboot(self, servo_id: int) -> None:
        self._run(f"reboot of servo {servo_id}", servo_id,
                  lambda: (None, *self.ph.reboot(self.port, servo_id)))

    def sync_read(self, address: int, size: int, servo_ids: list[int]) -> dict[int, bytes]:
        """One group sync read; on failure the servos that do not answer a ping are named."""
        group = _StatusKeepingSyncRead(self.port, self.ph, address, size)
        for servo_id in servo_ids:
            group.addParam(servo_id)

        def call():
            result = group.txRxPacket()
            data = {i: bytes(group.data_dict[i]) for i in servo_ids} \
                if result == sdk.COMM_SUCCESS else {}
            return data, result, 0

        try:
            data = self._run(f"sync read of {size} bytes at {address}", None, call)
        except DynamixelError as err:
            if err.link_lost:
                raise
            absent, damaged = self.probe(servo_ids)
            if absent:  # silence: a servo is missing (its corrupted neighbours named too)
                also = (f"; servo(s) {damaged} answered with damaged replies ({self._named(
                    damaged)})" if damaged else "")
                raise DynamixelError(f"servo(s) {absent} do not answer: {self._named(absent)} "
                                     f"({CAUSES}){also}", absent[0],
                                     silent=tuple(absent)) from None
            if damaged or err.corrupt:
                who = damaged or servo_ids
                raise DynamixelError(f"{err} (servo(s) {who}: {self._named(who)}): "
                                     f"{CORRUPTION_CAUSES}", who[0], corrupt=True) from None
            raise
        for servo_id, error in group.errors.items():  # only the alert bit: the data came
            self._note_alert(servo_id, error)
        return data

    def sync_write(self, address: int, size: int, values: dict[int, int]) -> None:
        group = sdk.GroupSyncWrite(self.port, self.ph, address, size)
        for servo_id, value in values.items():
            group.addParam(servo_id, list((int(value) & ((1 << 8 * size) - 1)).to_bytes(
                size, "little")))
        self._run(f"sync write of {size} bytes at {address}", None,
                  lambda: (None, group.txPacket(), 0))
